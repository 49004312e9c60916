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


def _runner(entry, capsys):
    def run(*args):
        try:
            code = entry([str(a) for a in args])
        except SystemExit as e:  # argparse exits on bad flags, as the console script would
            code = e.code
        captured = capsys.readouterr()
        return CliResult(code, captured.out, captured.err)

    return run


@pytest.fixture
def cli(capsys):
    """Run ``scenegen ARGS`` in-process through its entry point; returns code, stdout, stderr."""
    return _runner(main, capsys)


@pytest.fixture
def mtcm_cli(capsys):
    """The same for ``mtcm ARGS``."""
    from model.cli import main as mtcm
    return _runner(mtcm, capsys)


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


# --------------------------------------------------------------------------- annotate fixtures

@pytest.fixture(scope="session")
def ann_dataset(tmp_path_factory) -> Path:
    """Six boxes scenes with 2 templated instructions per target (read-only for the app)."""
    out = tmp_path_factory.mktemp("ann") / "ds"
    assert main(["--scenes", "6", "--seed", "2", "--out", str(out), "--width", "320",
                 "--height", "240", "--box-objects", "5-8", "--instructions", "2", "--quiet",
                 "--workers", "1"]) == 0
    return out


@pytest.fixture
def app(ann_dataset, tmp_path):
    from annotate import create_app
    return create_app({"DATASET": str(ann_dataset), "DATABASE": str(tmp_path / "test.sqlite3"),
                       "TESTING": True, "WTF_CSRF_ENABLED": False, "SECRET_KEY": "test",
                       "K_PER_TARGET": 2, "ANNOTATOR_QUOTA": 5})


@pytest.fixture
def client(app):
    return app.test_client()


class Actions:
    """Short steps that tests combine: invites, log-ins, tasks, studies."""

    def __init__(self, app):
        self.app = app

    def db(self):
        from annotate.db import connect
        return connect(self.app.config["DATABASE"])

    def invite(self, kind: str, uses: int = 1) -> str:
        from annotate.auth import create_invite
        return create_invite(self.db(), kind, uses)

    def join(self, kind: str):
        c = self.app.test_client()
        code = self.invite(kind)
        r = c.post(f"/join/{code}")
        assert r.status_code == 302, r.data
        return c

    def admin(self):
        from annotate.auth import create_admin
        try:
            create_admin(self.db(), "admin", "correct horse")
        except Exception:
            pass
        c = self.app.test_client()
        r = c.post("/login", data={"username": "admin", "password": "correct horse"})
        assert r.status_code == 302
        return c

    def study(self, trials: int = 4, practice: int = 1, catch: int = 1, split: str = "train"):
        from annotate.study import create_study
        return create_study(self.db(), self.app.extensions["fetchlab_dataset"], f"s{trials}",
                            split, "any", trials, practice, catch, 0)

    def subject(self, **kw):
        self.study(**kw) if not self.db().execute("SELECT 1 FROM studies").fetchone() else None
        c = self.join("subject")
        assert c.post("/study/", data={"consent": "yes"}).status_code == 302
        return c


@pytest.fixture
def actions(app):
    return Actions(app)


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    """Ten small boxes scenes with two templated instructions per target, for the model tests
    (test_model_encoders.py has its own, module-scoped)."""
    out = tmp_path_factory.mktemp("model") / "tiny"
    assert main(["--scenes", "10", "--out", str(out), "--width", "160", "--height", "120",
                 "--box-objects", "4-6", "--instructions", "2", "--quiet", "--workers", "1",
                 "--seed", "4"]) == 0
    return out


@pytest.fixture(scope="session")
def sets(tiny):
    from model.train import load_sets
    return load_sets([tiny], 50, progress=False)
