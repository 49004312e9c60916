"""The annotate command line, and the routes the other tests do not reach."""
from __future__ import annotations

import io
import shutil

from annotate.cli import main
from scenegen.dataset import Dataset


def test_cli_admin_invite_study_export(ann_dataset, tmp_path, capsys, monkeypatch):
    ds = tmp_path / "ds"
    shutil.copytree(ann_dataset, ds)
    monkeypatch.setattr("sys.stdin", io.StringIO("a long password\n"))
    assert main(["create-admin", str(ds), "--username", "boss"]) == 0
    assert "admin 'boss' can log in" in capsys.readouterr().out
    assert (ds / "annotate.sqlite3").exists()  # the default database lives in the dataset
    monkeypatch.setattr("sys.stdin", io.StringIO("short\n"))
    assert main(["create-admin", str(ds), "--username", "boss"]) == 2
    assert "at least 8 characters" in capsys.readouterr().err
    assert main(["invite", str(ds), "--kind", "subject", "--uses", "2"]) == 0
    assert capsys.readouterr().out.startswith("/join/")
    assert main(["study", str(ds), "--split", "train", "--trials", "3", "--practice", "1",
                 "--catch", "1"]) == 0
    assert "study 1 (study) is open: 3 trials from train" in capsys.readouterr().out
    assert main(["study", str(ds), "--trials", "999999"]) == 2
    assert "only" in capsys.readouterr().err
    before = len(Dataset(ds).instructions())
    assert main(["export", str(ds)]) == 0
    assert "0 instructions and 0 trials written" in capsys.readouterr().out
    assert len(Dataset(ds).instructions()) == before  # nothing of the templated set is lost
    assert main(["export", str(tmp_path / "missing")]) == 2
    assert "dataset folder does not exist" in capsys.readouterr().err


def test_logout_thumb_and_debrief_redirects(app, actions):
    admin = actions.admin()
    r = admin.get("/admin/thumb/s000000/o0.png")
    assert r.status_code == 200 and r.data[:4] == b"\x89PNG"
    assert admin.post("/logout").status_code == 302
    assert admin.get("/admin/").status_code == 302  # logged out
    sub = actions.subject(trials=2, practice=0, catch=0)
    assert sub.get("/study/debrief").headers["Location"].endswith("/study/run")
    fresh = actions.join("subject")
    assert fresh.get("/study/debrief").headers["Location"].endswith("/study/")
    assert actions.join("annotator").get("/").headers["Location"].endswith("/annotate/")
    assert sub.get("/").headers["Location"].endswith("/study/")
