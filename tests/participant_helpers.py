"""Steps the participant and study tests share: a study with its platform entry invite,
entering by a Prolific-style link, answering trials."""
from __future__ import annotations

from annotate.db import connect

PID = "5f1c2a9b8e7d6c5b4a39281f"
PROLIFIC = f"PROLIFIC_PID={PID}&STUDY_ID=st_1&SESSION_ID=se-1"


def make_study(app, name=None, trials=3, practice=1, catch=1, places=50, **settings):
    """A study with its platform entry invite; returns (study id, invite code)."""
    from annotate.admin_studies import open_entry
    from annotate.study import create_study, study_settings
    db = connect(app.config["DATABASE"])
    sid = create_study(db, app.extensions["fetchlab_dataset"], name, "train", "any", trials,
                       practice, catch, 0, study_settings(**settings))
    return sid, open_entry(db, sid, places)


def db(app):
    return connect(app.config["DATABASE"])


def enter(app, code, query=PROLIFIC, client=None):
    c = client or app.test_client()
    return c, c.get(f"/p/{code}?{query}")


def consented(app, code, query=PROLIFIC):
    c, r = enter(app, code, query)
    assert r.status_code == 302 and r.headers["Location"].endswith("/study/"), r.data
    assert c.post("/study/", data={"consent": "yes"}).status_code == 302
    return c


def state(c):
    r = c.get("/api/study/state")
    assert r.status_code == 200, r.data
    return r.get_json()


def pickable_point(view, scene_id: str, object_id: str) -> tuple[float, float]:
    """The point nearest an object's box centre that the app attributes to that object.  The app
    takes the smallest candidate box containing a click, so a box's centre can lie in a smaller
    neighbour's box (a flute lying across headphones): a careful subject clicks elsewhere."""
    x, y, w, h = next(o["bbox"] for o in view.scenes[scene_id]["objects"]
                      if o["object_id"] == object_id)
    cx, cy = x + w / 2, y + h / 2
    pixels = sorted(((x + i + 0.5, y + j + 0.5) for i in range(int(w)) for j in range(int(h))),
                    key=lambda q: (q[0] - cx) ** 2 + (q[1] - cy) ** 2)
    hit = next((q for q in [(cx, cy), *pixels] if view.pick(scene_id, *q) == object_id), None)
    assert hit is not None, f"{object_id} of {scene_id} cannot be clicked: smaller boxes cover it"
    return hit


def point(app, s, target=True):
    """A point that clicks the trial's target (or another object): see pickable_point."""
    view = app.extensions["fetchlab_dataset"]
    row = db(app).execute("SELECT t.scene_id, t.target_id FROM trial_items t JOIN sessions s ON "
                          "s.id = t.session_id WHERE t.idx = ? ORDER BY s.created_at DESC LIMIT 1",
                          (s["idx"],)).fetchone()
    obj = next(o for o in view.scenes[row["scene_id"]]["objects"]
               if (o["object_id"] == row["target_id"]) == target)
    return pickable_point(view, row["scene_id"], obj["object_id"])


def empty_point(app, s):
    """A pixel of the trial's image that is on no candidate object."""
    view = app.extensions["fetchlab_dataset"]
    scene_id = s["image_url"].rsplit("/", 1)[1]
    for y in range(0, s["height"], 4):
        for x in range(0, s["width"], 4):
            if view.pick(scene_id, x, y) is None:
                return x, y
    raise AssertionError("no empty spot")


def answer(c, s, x, y, rt=700.0):
    return c.post("/api/study/answer", json={"idx": s["idx"], "x": x, "y": y, "rt_ms": rt})


def finish(app, c):
    s = state(c)
    while not s["finished"]:
        s = answer(c, s, *point(app, s)).get_json()["next"]
    return s
