"""The study's end-to-end dataset, built once per test session and shared by the study test
modules: `study sample` (from the train split, so the runs below are in-sample) → `annotate
study --items` → three subjects through annotate's trial API → `annotate export` → two real
`mtcm train` + `mtcm predict` runs."""
from __future__ import annotations

import shutil
from pathlib import Path

SKILLS = {0: 1.0, 1: 0.75, 2: 0.5}  # share of trials each subject answers by clicking the target


def clicks(app, s, right: bool):
    from annotate.db import connect
    row = connect(app.config["DATABASE"]).execute(
        "SELECT t.scene_id, t.target_id FROM trial_items t JOIN sessions s ON s.id = t.session_id "
        "WHERE t.idx = ? AND s.id = (SELECT id FROM sessions ORDER BY rowid DESC LIMIT 1)",
        (s["idx"],)).fetchone()
    from participant_helpers import pickable_point
    view = app.extensions["fetchlab_dataset"]
    objs = view.scenes[row["scene_id"]]["objects"]
    target = next(o for o in objs if o["object_id"] == row["target_id"])
    obj = target if right else max((o for o in objs if o is not target),
                                   key=lambda o: o["bbox"][2] * o["bbox"][3])
    return pickable_point(view, row["scene_id"], obj["object_id"])


def is_catch(app, s) -> bool:
    from annotate.db import connect
    row = connect(app.config["DATABASE"]).execute(
        "SELECT t.catch FROM trial_items t WHERE t.idx = ? AND t.session_id = (SELECT id FROM "
        "sessions ORDER BY rowid DESC LIMIT 1)", (s["idx"],)).fetchone()
    return bool(row["catch"])


def run_subjects(ds: Path, db: Path, skills: dict = SKILLS):
    from annotate import create_app
    from conftest import Actions
    app = create_app({"DATASET": str(ds), "DATABASE": str(db), "TESTING": True,
                      "WTF_CSRF_ENABLED": False, "SECRET_KEY": "t"})
    act = Actions(app)
    for k, skill in skills.items():
        c = act.join("subject")
        assert c.post("/study/", data={"consent": "yes"}).status_code == 302
        s, n = c.get("/api/study/state").get_json(), 0
        while not s.get("finished"):
            right = s["practice"] or (n * 7 + k) % 8 < 8 * skill
            if skill < 0.6 and is_catch(app, s):
                right = False  # the weakest subject misses its catch trials, whichever they are
            x, y = clicks(app, s, right)
            r = c.post("/api/study/answer", json={"idx": s["idx"], "x": x, "y": y,
                                                  "rt_ms": 700.0 + 37 * n + 90 * k})
            assert r.status_code == 200, r.data
            s, n = r.get_json()["next"], n + 1


def build(ann_dataset: Path, tmp_path_factory) -> Path:
    """The dataset (built on the first call of the session, reused after)."""
    from annotate.cli import main as annotate
    from model.cli import main as mtcm
    from study.cli import main as study
    root = tmp_path_factory.getbasetemp() / "study-e2e"
    ds = root / "ds"
    if (root / "done").exists():
        return ds
    shutil.rmtree(root, ignore_errors=True)
    root.mkdir()
    shutil.copytree(ann_dataset, ds)
    assert study(["sample", str(ds), "--n", "12", "--split", "train", "--practice", "1",
                  "--name", "pilot", "--seed", "3"]) == 0
    db = root / "a.sqlite3"
    assert annotate(["study", str(ds), "--db", str(db), "--items",
                     str(ds / "studies" / "pilot.json"), "--catch", "1"]) == 0
    run_subjects(ds, db)
    assert annotate(["export", str(ds), "--db", str(db)]) == 0
    for seed in (0, 1):
        run = root / f"run{seed}"
        assert mtcm(["train", str(ds), "--out", str(run), "--epochs", "6", "--seed", str(seed),
                     "--quiet"]) == 0
        assert mtcm(["predict", str(run / "last.pt"), str(ds), "--run", f"full-s{seed}",
                     "--split", "train", "--quiet"]) == 0
    (root / "done").write_text("")
    return ds
