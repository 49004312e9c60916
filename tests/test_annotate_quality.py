"""Quality control: settings (k, quota, m of n) from the CLI and the dashboard, pending / passed /
flagged items, catch-trial accuracy, kappa with prevalence and Gwet's AC1, the review of
instructions (accept, reject, edit, export rule), skips resolved, and the skip API (too-small
reason, cleaned notes, undo)."""
from __future__ import annotations

import itertools
import json
import shutil

import pytest

from annotate import create_app, settings
from annotate.cli import main as annotate
from annotate.progress import fleiss, gwet_ac1
from annotate.quality import clean_note
from conftest import Actions
from participant_helpers import pickable_point
from scenegen.dataset import Dataset


def next_task(c):
    r = c.post("/api/annotate/next", json={})
    assert r.status_code == 200, r.data
    return r.get_json()


def write(c, text):
    t = next_task(c)
    r = c.post("/api/annotate/submit", json={"assignment_id": t["assignment_id"], "text": text})
    assert r.status_code == 200, r.data
    return r.get_json()["instruction_id"]


def skip(c, reason="ambiguous", note=""):
    t = next_task(c)
    r = c.post("/api/annotate/skip", json={"assignment_id": t["assignment_id"], "reason": reason,
                                           "note": note})
    assert r.status_code == 200, r.data
    return t


# --------------------------------------------------------------------------- settings

def test_settings_default_to_the_app_config_and_are_checked(app, actions):
    db = actions.db()
    assert settings.get(db, app.config) == {"k": 2, "quota": 5, "flag_m": 2, "flag_n": 3}
    assert settings.update(db, app.config, flag_n=5, flag_m=None) == {
        "k": 2, "quota": 5, "flag_m": 2, "flag_n": 5}
    assert settings.sources(db) == {"k": "default", "quota": "default", "flag_m": "default",
                                    "flag_n": "set"}
    for bad, message in (({"k": 0}, "k must be an integer of at least 1"),
                         ({"quota": -1}, "quota must be"),
                         ({"flag_m": 6}, "need 1 <= flag-m <= flag-n"),
                         ({"flag_m": 0}, "need 1 <= flag-m <= flag-n")):
        with pytest.raises(ValueError, match=message) as e:
            settings.update(db, app.config, **bad)
        assert "\n" not in str(e.value)
    assert settings.get(db, app.config)["flag_n"] == 5  # a refused change leaves all as it was


def test_k_and_quota_from_the_database_rule_assignment(app, actions):
    settings.update(actions.db(), app.config, k=1, quota=1)
    a, b = actions.join("annotator"), actions.join("annotator")
    ta, tb = next_task(a), next_task(b)
    assert (ta["scene_id"], ta["target_bbox"]) != (tb["scene_id"], tb["target_bbox"])  # k = 1
    assert ta["quota"] == 1
    a.post("/api/annotate/submit", json={"assignment_id": ta["assignment_id"],
                                         "text": "bring me the thing in the box"})
    assert next_task(a) == {"finished": True}  # quota 1


def test_cli_settings_prints_sets_and_refuses(ann_dataset, tmp_path, capsys):
    ds = tmp_path / "ds"
    shutil.copytree(ann_dataset, ds)
    assert annotate(["settings", str(ds)]) == 0
    out = capsys.readouterr().out
    assert "k           3" in out and "quota      50" in out and "(default)" in out
    assert annotate(["settings", str(ds), "--k", "4", "--quota", "20", "--flag-m", "3",
                     "--flag-n", "5"]) == 0
    out = capsys.readouterr().out
    assert "k           4" in out and "set; default 3" in out and "flag-n      5" in out
    assert annotate(["settings", str(ds), "--flag-m", "6"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "annotate: error: need 1 <= flag-m <= flag-n, got flag-m 6 and flag-n 5"
    assert annotate(["settings", str(ds), "--k", "0"]) == 2
    assert "k must be an integer of at least 1" in capsys.readouterr().err
    app = create_app({"DATASET": str(ds), "SECRET_KEY": "x", "TESTING": True})
    from annotate.db import connect
    assert settings.get(connect(app.config["DATABASE"]), app.config) == {
        "k": 4, "quota": 20, "flag_m": 3, "flag_n": 5}


def test_cli_settings_options_say_their_default():
    from annotate.cli import parser
    sub = next(a for a in parser()._actions if hasattr(a, "choices") and a.choices)
    p = sub.choices["settings"]
    helps = {a.option_strings[0]: a.help for a in p._actions if a.option_strings}
    for opt in ("--k", "--quota", "--flag-m", "--flag-n"):
        assert "default" in helps[opt], opt


def test_dashboard_settings_form(app, actions):
    admin = actions.admin()
    page = admin.get("/admin/").get_data(as_text=True)
    assert 'id="settings-form"' in page and 'name="flag_n" value="3"' in page
    admin.post("/admin/review/settings", data={"k": "2", "quota": "5", "flag_m": "2",
                                               "flag_n": "3"})  # saved unchanged
    assert set(settings.sources(actions.db()).values()) == {"default"}  # nothing pinned
    r = admin.post("/admin/review/settings", data={"k": "4", "quota": "9", "flag_m": "1",
                                                   "flag_n": "2"})
    assert r.status_code == 302 and r.headers["Location"].endswith("/admin/#quality")
    assert settings.get(actions.db(), app.config) == {"k": 4, "quota": 9, "flag_m": 1, "flag_n": 2}
    admin.post("/admin/review/settings", data={"k": "4", "quota": "5", "flag_m": "1"})
    assert settings.sources(actions.db())["quota"] == "set"  # 5 equals the default, but was set
    assert settings.get(actions.db(), app.config)["quota"] == 5
    page = admin.get("/admin/").get_data(as_text=True)
    assert "Targets with 0…4 instructions" in page and 'name="quota" value="5"' in page
    r = admin.post("/admin/review/settings", data={"flag_m": "3"})
    assert r.status_code == 400 and b"need 1 &lt;= flag-m &lt;= flag-n" in r.data
    r = admin.post("/admin/review/settings", data={"k": "many"})
    assert r.status_code == 400 and b"k must be an integer" in r.data
    assert actions.join("annotator").post("/admin/review/settings", data={"k": "1"}).status_code == 403
    assert app.test_client().post("/admin/review/settings").status_code == 302  # to the log-in


# --------------------------------------------------------------------------- m of n, catch, AC1

def wrong_click(view, scene_id, target_id):
    """A click on another object (a click on no object is no answer)."""
    for o in view.scenes[scene_id]["objects"]:
        x, y = pickable_point(view, scene_id, o["object_id"])
        if view.pick(scene_id, x, y) not in (None, target_id):
            return x, y
    raise AssertionError("no other object to click")


def human_study(app, actions, text="bring me the small thing in that box"):
    """One app-written instruction as the only item of a study; returns (iid, right click,
    wrong click)."""
    from annotate.study import create_study
    iid = write(actions.join("annotator"), text)
    db = actions.db()
    row = db.execute("SELECT t.split, t.scene_id, t.object_id FROM instructions i JOIN targets t "
                     "ON t.id = i.target_id WHERE i.instruction_id = ?", (iid,)).fetchone()
    create_study(db, app.extensions["fetchlab_dataset"], "h", row["split"], "human", 1, 0, 0, 0)
    view = app.extensions["fetchlab_dataset"]
    return (iid, pickable_point(view, row["scene_id"], row["object_id"]),
            wrong_click(view, row["scene_id"], row["object_id"]))


def subject_answers(actions, x, y):
    c = actions.join("subject")
    assert c.post("/study/", data={"consent": "yes"}).status_code == 302
    r = c.post("/api/study/answer", json={"idx": 0, "x": x, "y": y, "rt_ms": 700})
    assert r.status_code == 200, r.data


def exported(admin, iid):
    lines = admin.get("/admin/export/instructions.jsonl").get_data(as_text=True).splitlines()
    return next(json.loads(x) for x in lines if json.loads(x)["instruction_id"] == iid)


def test_pending_then_flagged_or_passed(app, actions):
    iid, right, wrong = human_study(app, actions)
    admin = actions.admin()
    assert exported(admin, iid)["validation"] == {"answers": 0, "correct": 0, "flagged": None,
                                                  "status": "pending"}
    subject_answers(actions, *right)
    subject_answers(actions, *wrong)
    assert exported(admin, iid)["validation"] == {"answers": 2, "correct": 1, "flagged": None,
                                                  "status": "pending"}  # 2 < n = 3
    page = admin.get("/admin/").get_data(as_text=True)
    assert "pending: 1" in page and 'class="status-pending">pending</td>' in page
    settings.update(actions.db(), app.config, flag_n=2)  # now checked: 1 < m = 2
    assert exported(admin, iid)["validation"] == {"answers": 2, "correct": 1, "flagged": True,
                                                  "status": "flagged"}
    assert "flagged: 1" in admin.get("/admin/").get_data(as_text=True)
    settings.update(actions.db(), app.config, flag_m=1)
    assert exported(admin, iid)["validation"]["status"] == "passed"
    assert exported(admin, iid)["validation"]["flagged"] is False


def brute_force(items: list[list[int]]) -> dict:
    """Agreement computed the long way: every ordered pair of different raters on every item."""
    pairs = agree = 0
    for answers in items:
        for i, j in itertools.permutations(range(len(answers)), 2):
            pairs += 1
            agree += answers[i] == answers[j]
    p_a = agree / pairs
    q = sum(map(sum, items)) / sum(map(len, items))
    p_e_ac1 = q * (1 - q) + (1 - q) * q  # chance agreement of AC1: sum of pi_k (1 - pi_k)
    p_e_kappa = q * q + (1 - q) * (1 - q)
    return {"raw": p_a, "ac1": (p_a - p_e_ac1) / (1 - p_e_ac1),
            "kappa": (p_a - p_e_kappa) / (1 - p_e_kappa), "prevalence": q}


@pytest.mark.parametrize("items", [
    [[1, 1]] * 8 + [[0, 0]] + [[1, 0]],  # 2 raters: p_a 0.9, q 0.85, AC1 0.8658, kappa 0.6078
    [[1, 1, 1]] * 9 + [[1, 1, 0]],  # the paradox: 93 % agreement, kappa below 0, AC1 0.93
    [[1, 0, 1, 1], [0, 0, 0, 1], [1, 1, 1, 1], [0, 1, 0, 0], [1, 1, 0, 1]],
])
def test_ac1_and_kappa_against_a_brute_force_count(items):
    table = [[sum(v), len(v) - sum(v)] for v in items]
    got = {**fleiss(table), **gwet_ac1(table)}
    want = brute_force(items)
    for key in ("raw", "ac1", "kappa", "prevalence"):
        assert got[key] == pytest.approx(want[key], abs=1e-4), key


def test_ac1_worked_example_and_the_paradox():
    two = [[2, 0]] * 8 + [[0, 2]] + [[1, 1]]
    assert gwet_ac1(two) == {"prevalence": 0.85, "ac1": pytest.approx(0.8658, abs=1e-4)}
    paradox = [[3, 0]] * 9 + [[2, 1]]
    assert fleiss(paradox)["raw"] == pytest.approx(0.9333, abs=1e-4)
    assert fleiss(paradox)["kappa"] < 0 < 0.9 < gwet_ac1(paradox)["ac1"]


def test_catch_accuracy_and_agreement_on_the_dashboard(app, actions):
    from annotate.progress import agreement, subject_accuracy
    actions.study(trials=4, practice=0, catch=2)
    view = app.extensions["fetchlab_dataset"]
    for wrong_on_catch in (False, True):
        c = actions.join("subject")
        c.post("/study/", data={"consent": "yes"})
        sid = actions.db().execute("SELECT id FROM sessions ORDER BY rowid DESC").fetchone()[0]
        for it in actions.db().execute("SELECT * FROM trial_items WHERE session_id = ? ORDER BY "
                                       "idx", (sid,)).fetchall():
            right = not (wrong_on_catch and it["catch"])
            x, y = (pickable_point if right else wrong_click)(view, it["scene_id"], it["target_id"])
            r = c.post("/api/study/answer", json={"idx": it["idx"], "x": x, "y": y, "rt_ms": 500})
            assert r.status_code == 200, r.data
    acc = {s["name"]: s for s in subject_accuracy(actions.db())}
    assert (acc["p01"]["catch_answered"], acc["p01"]["catch_correct"]) == (2, 2)
    assert (acc["p02"]["catch_answered"], acc["p02"]["catch_correct"]) == (2, 0)
    a = agreement(actions.db())
    assert a["items"] == 4 and a["raters"] == 2 and a["prevalence"] == 0.75  # 6 of 8 right
    assert a["ac1"] == pytest.approx(brute_force([[1, 1], [1, 1], [1, 0], [1, 0]])["ac1"], abs=1e-4)
    page = actions.admin().get("/admin/").get_data(as_text=True)
    table = page[page.index('id="catch"'):page.index("</table>", page.index('id="catch"'))]
    assert "<td>p01</td>" in table and "100.0 %" in table and "0.0 %" in table
    assert "Gwet's AC1 " + str(a["ac1"]) in page and 'prevalence of "correct" 0.75' in page
    assert "kappa paradox" in page


# --------------------------------------------------------------------------- review

def test_accept_reject_edit_and_the_export_rule(app, actions, ann_dataset, tmp_path):
    ds = tmp_path / "ds"
    shutil.copytree(ann_dataset, ds)
    app2 = create_app({"DATASET": str(ds), "DATABASE": str(tmp_path / "r.sqlite3"),
                       "TESTING": True, "WTF_CSRF_ENABLED": False, "SECRET_KEY": "x"})
    act = Actions(app2)
    ann = act.join("annotator")
    keep, drop, fix = (write(ann, t) for t in ("bring me the first object please",
                                               "bring me the second object please",
                                               "bring me teh third object please"))
    admin = act.admin()
    assert admin.post("/admin/export-to-dataset").status_code == 200  # all three exported
    assert {keep, drop, fix} <= {r["instruction_id"] for r in Dataset(ds).instructions()}
    review = lambda iid, **f: admin.post(f"/admin/review/instructions/{iid}", data=f)  # noqa: E731
    assert review(keep, action="accept").status_code == 302
    assert review(drop, action="reject").headers["Location"].endswith("/admin/#review")
    assert review(fix, action="edit", text="  bring me the third object please ").status_code == 302
    assert review(fix, action="edit", text="x").status_code == 422  # the text rules hold
    assert review(fix, action="edit", text="bring me the third object please").status_code == 302
    assert review("h-nope", action="accept").status_code == 404
    assert review(keep, action="burn").status_code == 400
    db = act.db()
    rows = {r["instruction_id"]: r for r in db.execute("SELECT * FROM instructions")}
    assert rows[keep]["review"] == "accepted" and rows[keep]["reviewed_by"] == "admin"
    assert rows[drop]["review"] == "rejected" and rows[drop]["reviewed_at"]
    assert rows[fix]["text"] == "bring me the third object please"
    assert rows[fix]["review"] == "unreviewed"
    edits = db.execute("SELECT * FROM instruction_edits").fetchall()  # one: the no-op is not kept
    assert [(e["instruction_id"], e["old_text"], e["new_text"], e["editor"]) for e in edits] == [
        (fix, "bring me teh third object please", "bring me the third object please", "admin")]
    jsonl = admin.get("/admin/export/instructions.jsonl").get_data(as_text=True)
    assert keep in jsonl and fix in jsonl and drop not in jsonl
    assert '"review": "accepted"' in jsonl and '"review": "unreviewed"' in jsonl
    assert drop not in admin.get("/admin/export/instructions.csv").get_data(as_text=True)
    r = admin.post("/admin/export-to-dataset")
    assert b"2 instructions" in r.data and b"1 rejected instructions" in r.data
    ids = {r["instruction_id"]: r for r in Dataset(ds).instructions()}
    assert drop not in ids and keep in ids  # the earlier copy of the rejected one is gone
    assert ids[fix]["text"] == "bring me the third object please"
    page = admin.get("/admin/").get_data(as_text=True)
    assert 'class="review-rejected"' in page and "bring me teh third object please" in page
    assert annotate(["export", str(ds), "--db", str(tmp_path / "r.sqlite3")]) == 0
    assert drop not in {r["instruction_id"] for r in Dataset(ds).instructions()}
    assert review(drop, action="unreview").status_code == 302  # back in on the next export
    assert drop in admin.get("/admin/export/instructions.jsonl").get_data(as_text=True)


def test_review_routes_are_admin_only(app, actions):
    iid = write(actions.join("annotator"), "bring me the red object please")
    for path in (f"/admin/review/instructions/{iid}", "/admin/review/skips/1"):
        assert app.test_client().post(path, data={"action": "reject"}).status_code == 302
        assert actions.join("annotator").post(path, data={"action": "reject"}).status_code == 403
    assert actions.db().execute("SELECT review FROM instructions").fetchone()[0] == "unreviewed"


# --------------------------------------------------------------------------- skips

def test_skips_are_resolved_or_returned_to_the_pool(app, actions):
    c = actions.join("annotator")
    first = skip(c, "wrong_box", "box is off")
    second = skip(c, "ambiguous", "three of them")
    admin = actions.admin()
    page = admin.get("/admin/").get_data(as_text=True)
    assert "box is off" in page and "three of them" in page
    r = admin.post(f"/admin/review/skips/{first['assignment_id']}", data={"action": "resolve",
                                                                          "note": "box fixed"})
    assert r.status_code == 302 and r.headers["Location"].endswith("#skipped")
    row = actions.db().execute("SELECT * FROM assignments WHERE id = ?",
                               (first["assignment_id"],)).fetchone()
    assert row["status"] == "skipped" and row["resolved_by"] == "admin" and row["resolved_at"]
    assert row["resolution"] == "box fixed"
    page = admin.get("/admin/").get_data(as_text=True)
    queue = page[page.index('id="skipped"'):]
    assert "box is off" not in queue and "three of them" in queue  # resolved: out of the queue
    r = admin.post(f"/admin/review/skips/{first['assignment_id']}", data={"action": "resolve"})
    assert r.status_code == 409
    assert admin.post(f"/admin/review/skips/{second['assignment_id']}",
                      data={"action": "burn"}).status_code == 400
    assert admin.post(f"/admin/review/skips/{second['assignment_id']}",
                      data={"action": "return"}).status_code == 302
    assert actions.db().execute("SELECT 1 FROM assignments WHERE id = ?",
                                (second["assignment_id"],)).fetchone() is None
    assert admin.post("/admin/review/skips/99999", data={"action": "return"}).status_code == 404
    # The returned target can come to the same annotator again (it was never theirs twice).
    app.config["ANNOTATOR_QUOTA"] = 100
    seen = set()
    for _ in range(60):
        t = next_task(c)
        if t["finished"]:
            break
        seen.add((t["scene_id"], tuple(t["target_bbox"])))
        skip_r = c.post("/api/annotate/skip", json={"assignment_id": t["assignment_id"],
                                                    "reason": "ambiguous"})
        assert skip_r.status_code == 200
    assert (second["scene_id"], tuple(second["target_bbox"])) in seen
    assert (first["scene_id"], tuple(first["target_bbox"])) not in seen


def test_too_small_reason_and_notes_are_cleaned(actions):
    c = actions.join("annotator")
    note = ("\x1b[31mred\x1b[0m text\u202e gnp.exe\u2066 x\u2069 \x00bell\x07 "
            "cafe\u0301 " + "z" * 600)
    skip(c, "too_small", note)
    stored = actions.db().execute("SELECT skip_reason, skip_note FROM assignments").fetchone()
    assert stored["skip_reason"] == "too_small"
    assert stored["skip_note"].startswith("red text gnp.exe x bell café zzz")
    assert len(stored["skip_note"]) == 500
    assert not any(ch in stored["skip_note"] for ch in "\x1b\u202e\u2066\u2069\x00\x07")
    page = actions.join("annotator").get("/annotate/task").get_data(as_text=True)
    assert 'value="too_small"' in page and "too small / cannot see it" in page
    assert 'id="skip-note"' in page and 'id="zoom"' in page and 'id="undo-skip"' in page


def test_a_lone_surrogate_in_a_note_is_no_500(actions):
    c = actions.join("annotator")
    t = next_task(c)
    body = '{"assignment_id": %d, "reason": "too_small", "note": "a\\ud800b \\udfff"}' % (
        t["assignment_id"])
    r = c.post("/api/annotate/skip", data=body, content_type="application/json")
    assert r.status_code == 200, r.data
    note = actions.db().execute("SELECT skip_note FROM assignments").fetchone()[0]
    note.encode("utf-8")  # storable, printable
    assert note in ("ab", "a\ufffdb \ufffd")  # dropped here, or replaced when JSON is read
    assert clean_note("a\ud800b\udfff") == "ab"  # the cleaning itself drops them too


def test_undo_skip_brings_the_task_back(app, actions):
    c = actions.join("annotator")
    assert c.post("/api/annotate/undo-skip", json={}).status_code == 404  # nothing to undo
    skipped = skip(c, "too_small", "tiny")
    now = next_task(c)
    assert now["assignment_id"] != skipped["assignment_id"]
    r = c.post("/api/annotate/undo-skip", json={})
    assert r.status_code == 200 and r.get_json()["assignment_id"] == skipped["assignment_id"]
    back = next_task(c)
    assert back["assignment_id"] == skipped["assignment_id"] and back["done"] == 0
    row = actions.db().execute("SELECT * FROM assignments WHERE id = ?",
                               (skipped["assignment_id"],)).fetchone()
    assert row["status"] == "reserved" and row["skip_reason"] is None and row["skip_note"] is None
    assert c.post("/api/annotate/submit", json={"assignment_id": back["assignment_id"],
                  "text": "the tiny thing at the back"}).status_code == 200
    assert next_task(c)["assignment_id"] == now["assignment_id"]  # then the other task again


def test_undo_skip_refused_when_the_target_filled_up(app, actions):
    settings.update(actions.db(), app.config, k=1)
    a, b = actions.join("annotator"), actions.join("annotator")
    skipped = skip(a)
    tb = next_task(b)  # the skip freed the target: b gets it and writes
    assert (tb["scene_id"], tb["target_bbox"]) == (skipped["scene_id"], skipped["target_bbox"])
    assert b.post("/api/annotate/submit", json={"assignment_id": tb["assignment_id"],
                  "text": "the object in the corner of it"}).status_code == 200
    r = a.post("/api/annotate/undo-skip", json={})
    assert r.status_code == 409 and "cannot come back" in r.get_json()["error"]
    # A skip an admin has resolved is no longer the annotator's to undo.
    c = actions.join("annotator")
    mine = skip(c)
    actions.admin().post(f"/admin/review/skips/{mine['assignment_id']}", data={"action": "resolve"})
    assert c.post("/api/annotate/undo-skip", json={}).status_code == 404
