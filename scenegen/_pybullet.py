"""Import pybullet without its "pybullet build time" banner.

The C extension prints the banner on stderr at import, where it would sit in every CLI error
message and test log.  fd 2 points at /dev/null for the import only (Python errors during the
import still arrive as exceptions).
"""
from __future__ import annotations

import ctypes
import os
import sys


def _quiet_import():
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        import pybullet
        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
        try:
            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):
            pass
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


pybullet = _quiet_import()
