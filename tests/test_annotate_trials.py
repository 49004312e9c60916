"""Trials: consent, practice with feedback, scored answers saved idempotently, resume, debrief."""
from __future__ import annotations

import json

import pytest

from scenegen.dataset import validate_dataset


def state(c):
    r = c.get("/api/study/state")
    assert r.status_code == 200, r.data
    return r.get_json()


def centre(app, s, target=True):
    """Click coordinates on the trial's target (or another object): see pickable_point."""
    view = app.extensions["fetchlab_dataset"]
    from annotate.db import connect
    row = connect(app.config["DATABASE"]).execute(
        "SELECT scene_id, target_id FROM trial_items WHERE idx = ? ORDER BY rowid DESC LIMIT 1",
        (s["idx"],)).fetchone()
    from participant_helpers import pickable_point
    objs = view.scenes[row["scene_id"]]["objects"]
    obj = next(o for o in objs if (o["object_id"] == row["target_id"]) == target)
    return pickable_point(view, row["scene_id"], obj["object_id"])


def answer(c, s, x, y, rt=900.0):
    return c.post("/api/study/answer", json={"idx": s["idx"], "x": x, "y": y, "rt_ms": rt})


def test_consent_is_required(actions):
    actions.study()
    c = actions.join("subject")
    assert c.get("/study/run").headers["Location"].endswith("/study/")
    page = c.get("/study/")
    assert page.status_code == 200 and b"agree to take part" in page.data
    assert c.post("/study/", data={}).status_code == 400
    assert c.get("/api/study/state").status_code == 409
    assert c.post("/study/", data={"consent": "yes"}).status_code == 302
    assert c.get("/study/run").status_code == 200


def test_no_study_open(actions):
    c = actions.join("subject")
    r = c.get("/study/")
    assert r.status_code == 409 and b"no study is open" in r.data


def test_practice_feedback_then_scored_trials_and_debrief(app, actions):
    c = actions.subject(trials=3, practice=1, catch=1)
    s = state(c)
    assert s["practice"] and s["idx"] == 0 and s["total"] == 4
    assert "target" not in json.dumps(s) and "bbox" not in json.dumps(s)  # nothing given away
    r = answer(c, s, *centre(app, s))
    body = r.get_json()
    assert r.status_code == 200 and body["feedback"]["correct"] is True
    s = body["next"]
    assert not s["practice"]
    r = answer(c, s, *centre(app, s, target=False))  # another object: a wrong answer
    assert "feedback" not in r.get_json()  # scored: no feedback, no true answer
    s = r.get_json()["next"]
    for _ in range(2):
        r = answer(c, s, *centre(app, s))
        s = r.get_json()["next"]
    assert s["finished"]
    page = c.get("/study/debrief")
    assert b"You found 2 of 3 objects" in page.data


def test_answers_are_idempotent_and_in_order(app, actions):
    c = actions.subject(trials=3, practice=0, catch=0)
    s = state(c)
    x, y = centre(app, s)
    first = answer(c, s, x, y, 812.5)
    assert first.status_code == 200
    again = answer(c, s, x, y, 812.5)  # a retry of the same answer: same result, stored once
    assert again.status_code == 200 and again.get_json()["next"] == first.get_json()["next"]
    other = answer(c, s, x + 1, y, 812.5)
    assert other.status_code == 409 and "already answered" in other.get_json()["error"]
    nxt = first.get_json()["next"]
    skip_ahead = c.post("/api/study/answer", json={"idx": nxt["idx"] + 1, "x": 1, "y": 1, "rt_ms": 5})
    assert skip_ahead.status_code == 409 and "first" in skip_ahead.get_json()["error"]
    n = actions.db().execute("SELECT COUNT(*) FROM responses").fetchone()[0]
    assert n == 1


@pytest.mark.parametrize("body, status, message", [
    ({"idx": "0", "x": 1, "y": 1, "rt_ms": 1}, 400, "idx must be an integer"),
    ({"idx": 0, "x": -5, "y": 1, "rt_ms": 1}, 400, "x must be a number from 0"),
    ({"idx": 0, "x": 1, "y": 1e9, "rt_ms": 1}, 400, "y must be a number from 0"),
    ({"idx": 0, "x": 1, "y": 1, "rt_ms": "fast"}, 400, "rt_ms must be a number"),
    ({"idx": 0, "x": True, "y": 1, "rt_ms": 1}, 400, "x must be a number"),
    ({"idx": 77, "x": 1, "y": 1, "rt_ms": 1}, 404, "unknown trial 77"),
])
def test_bad_answers(actions, body, status, message):
    c = actions.subject(trials=2, practice=0, catch=0)
    r = c.post("/api/study/answer", json=body)
    assert r.status_code == status and message in r.get_json()["error"]


def test_reload_resumes_at_first_unanswered(app, actions):
    c = actions.subject(trials=4, practice=1, catch=0)
    s = state(c)
    answer(c, s, *centre(app, s))
    s = state(c)
    answer(c, s, *centre(app, s, target=False))
    assert state(c)["idx"] == 2  # a fresh page load asks the server where to continue
    assert c.get("/study/").headers["Location"].endswith("/study/run")  # consent not asked again


def test_each_subject_has_own_order_with_the_same_items(app, actions):
    actions.study(trials=6, practice=0, catch=2)
    for _ in range(2):
        actions.join("subject").post("/study/", data={"consent": "yes"})
    rows = actions.db().execute("SELECT s.id, s.seed, t.instruction_id, t.catch FROM sessions s "
                                "JOIN trial_items t ON t.session_id = s.id ORDER BY s.id, t.idx")
    by = {}
    seeds = {}
    for r in rows:
        by.setdefault(r["id"], []).append(r["instruction_id"])
        seeds[r["id"]] = r["seed"]
    a, b = by.values()
    assert sorted(a) == sorted(b) and a != b
    assert len(set(seeds.values())) == 2
    catch = actions.db().execute("SELECT COUNT(*) FROM trial_items WHERE catch").fetchone()[0]
    assert catch == 4  # 2 catch items, marked in both sessions


def test_study_sampling_errors(actions):
    with pytest.raises(ValueError, match="only .* instructions in split"):
        actions.study(trials=100000)
    from annotate.study import create_study
    with pytest.raises(ValueError, match="origin must be one of"):
        create_study(actions.db(), actions.app.extensions["fetchlab_dataset"], "x", "val", "bots",
                     1, 0, 0, 0)


def test_export_writes_contract_files(app, actions, ann_dataset, tmp_path):
    import shutil
    from annotate import create_app
    ds = tmp_path / "copy"
    shutil.copytree(ann_dataset, ds)
    app2 = create_app({"DATASET": str(ds), "DATABASE": str(tmp_path / "e.sqlite3"), "TESTING": True,
                       "WTF_CSRF_ENABLED": False, "SECRET_KEY": "x"})
    from conftest import Actions
    act = Actions(app2)
    ann = act.join("annotator")
    t = ann.post("/api/annotate/next", json={}).get_json()
    ann.post("/api/annotate/submit", json={"assignment_id": t["assignment_id"],
                                            "text": "=HYPERLINK(\"http://x\") bring me the mug"})
    c = act.subject(trials=2, practice=1, catch=0)
    for _ in range(3):
        s = state(c)
        answer(c, s, *centre(app2, s, target=False))
    before = len([r for r in __import__("scenegen.dataset", fromlist=["Dataset"]).Dataset(ds).instructions()])
    admin = act.admin()
    r = admin.post("/admin/export-to-dataset")
    assert r.status_code == 200 and b"1 instructions and 3 trials written" in r.data
    from scenegen.dataset import Dataset
    d = Dataset(ds)
    assert len(d.instructions()) == before + 1
    human = [i for i in d.instructions() if i["origin"] == "human"]
    assert human[0]["annotator"] == "a01" and human[0]["text"].startswith("=HYPERLINK")
    trials = d.trials()
    assert len(trials) == 3 and sum(t["practice"] for t in trials) == 1
    assert all(t["participant"] == "p01" for t in trials)
    assert validate_dataset(ds) == []
    admin.post("/admin/export-to-dataset")  # again: upsert, nothing doubled
    assert len(Dataset(ds).trials()) == 3 and len(Dataset(ds).instructions()) == before + 1
    csv = admin.get("/admin/export/instructions.csv").get_data(as_text=True)
    assert "'=HYPERLINK" in csv  # the formula is neutralised for spreadsheets
    assert admin.get("/admin/export/trials.jsonl").get_data(as_text=True).count("\n") == 3
    assert admin.get("/admin/export/secrets.txt").status_code == 404
