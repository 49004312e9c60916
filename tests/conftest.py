"""Shared fixtures: a small real dataset made once per session, and CLI runners."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from scenegen.cli import main

# Small images and few objects keep the real-PyBullet tests fast; the geometry is unchanged.
SMALL = ["--width", "200", "--height", "150", "--box-objects", "4-10", "--quiet"]


class CliResult:
    def __init__(self, code, out, err):
        self.code, self.out, self.err = code, out, err


@pytest.fixture
def cli(capsys):
    """Run ``scenegen ARGS`` in-process through its entry point; returns code, stdout, stderr."""

    def run(*args):
        try:
            code = main([str(a) for a in args])
        except SystemExit as e:  # argparse exits on bad flags, as the console script would
            code = e.code
        captured = capsys.readouterr()
        return CliResult(code, captured.out, captured.err)

    return run


def run_subprocess(*args, **kw) -> subprocess.CompletedProcess:
    """The real console script in a fresh interpreter (for cross-process determinism)."""
    exe = Path(sys.executable).with_name("scenegen")
    return subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, "PYTHONHASHSEED": "random"}, **kw)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "mixed"
    code = main(["--scenes", "16", "--layout", "mixed", "--seed", "7", "--out", str(out),
                 "--workers", "2", *SMALL])
    assert code == 0
    return out


@pytest.fixture(scope="session")
def full_size_dataset(tmp_path_factory) -> Path:
    """Default image size and object counts, both layouts."""
    out = tmp_path_factory.mktemp("data") / "full"
    code = main(["--scenes", "8", "--layout", "mixed", "--seed", "3", "--out", str(out),
                 "--workers", "2", "--quiet", "--previews"])
    assert code == 0
    return out
