"""The per-machine cache folder for files scenegen derives once and reuses in every process.

``$FETCHLAB_CACHE``, else ``~/.cache/fetchlab``.  Everything in it can be deleted: it is made
again on first use.  Writes are atomic (a temporary name, then ``os.replace``), so workers that
race on a first use each leave a whole file.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np


def root() -> Path:
    return Path(os.environ.get("FETCHLAB_CACHE") or Path.home() / ".cache" / "fetchlab")


def atomic_write(path: Path, write) -> None:
    """``write(tmp_path)``, then the file appears under ``path`` whole."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def derived_array(source: Path, kind: str, make) -> np.ndarray:
    """``make(source)``, cached under the cache folder for this file's path, size and mtime.

    Why: parsing a textured OBJ's vertices in Python costs ~20 ms a model (130 MB of text for
    the LIBERO models), paid again by every worker process; a cached .npy loads in well under a
    millisecond.  Where the cache cannot be written (a read-only home) it is just computed.
    """
    st = source.stat()
    key = hashlib.sha256(f"{source.resolve()}|{st.st_size}|{st.st_mtime_ns}".encode()).hexdigest()
    path = root() / kind / f"{key[:24]}.npy"
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        pass
    value = make(source)
    try:
        atomic_write(path, lambda tmp: _save(tmp, value))
    except OSError:
        pass
    return value


def _save(tmp: Path, value: np.ndarray) -> None:
    with open(tmp, "wb") as f:  # np.save on a name would append .npy to it
        np.save(f, value, allow_pickle=False)
