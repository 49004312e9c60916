"""The annotation flow through the Flask test client: assignment rules, quality checks, skips."""
from __future__ import annotations

import pytest


def next_task(c):
    r = c.post("/api/annotate/next", json={})
    assert r.status_code == 200, r.data
    return r.get_json()


def test_pages_need_the_right_login(client, actions):
    assert client.get("/annotate/").status_code == 302
    assert client.post("/api/annotate/next", json={}).status_code == 401
    assert client.get("/admin/").status_code == 302
    assert client.get("/").headers["Location"].endswith("/join")
    subject = actions.join("subject")
    assert subject.get("/annotate/").status_code == 403
    assert subject.get("/admin/").status_code == 403
    annotator = actions.join("annotator")
    r = annotator.get("/annotate/")
    assert r.status_code == 200 and b"Good" in r.data and b"Not good" in r.data
    assert annotator.get("/annotate/task").status_code == 200
    assert annotator.get("/study/").status_code == 403


def test_invites_are_checked(client, actions):
    assert client.get("/join/nope").status_code == 404
    assert client.post("/join/nope").status_code == 404
    code = actions.invite("annotator", uses=1)
    assert client.get(f"/join/{code}").status_code == 200
    assert client.post(f"/join/{code}").status_code == 302
    r = actions.app.test_client().post(f"/join/{code}")
    assert r.status_code == 410 and b"used up" in r.data
    assert client.post("/join", data={"code": ""}).status_code == 400
    assert client.post("/join", data={"code": code}).headers["Location"].endswith(f"/join/{code}")


def test_write_and_the_task_stays_put_on_reload(actions):
    c = actions.join("annotator")
    t = next_task(c)
    assert {"assignment_id", "image_url", "target_bbox", "source_bbox", "source_name"} <= set(t)
    assert t["done"] == 0 and t["quota"] == 5
    assert next_task(c)["assignment_id"] == t["assignment_id"]  # a reload shows the same task
    img = c.get(t["image_url"])
    assert img.status_code == 200 and img.data[:4] == b"\x89PNG"
    r = c.post("/api/annotate/submit", json={"assignment_id": t["assignment_id"],
                                              "text": "  Bring me the\u0007 red mug in the top left box  "})
    assert r.status_code == 200
    row = actions.db().execute("SELECT * FROM instructions").fetchone()
    assert row["text"] == "Bring me the red mug in the top left box"  # trimmed, control char gone
    assert row["time_spent_ms"] >= 0
    t2 = next_task(c)
    assert t2["assignment_id"] != t["assignment_id"] and t2["done"] == 1
    r = c.post("/api/annotate/submit", json={"assignment_id": t["assignment_id"], "text": "again please"})
    assert r.status_code == 409 and "already done" in r.get_json()["error"]


@pytest.mark.parametrize("body, status, message", [
    ({"assignment_id": None, "text": "bring me the mug"}, 400, "assignment_id must be an integer"),
    ({"assignment_id": 99999, "text": "bring me the mug"}, 404, "unknown assignment 99999"),
    ({"assignment_id": "ID", "text": "bring me the mug"}, 400, "assignment_id must be an integer"),
    ({"text": 5}, 400, "text must be a string"),
    ({"text": "   "}, 422, "the instruction is empty"),
    ({"text": "mug"}, 422, "too short"),
    ({"text": "x" * 301}, 422, "too long"),
    ({"text": "1234567890 12345"}, 422, "needs words"),
])
def test_bad_submissions(actions, body, status, message):
    c = actions.join("annotator")
    t = next_task(c)
    body = {"assignment_id": t["assignment_id"], **body}
    r = c.post("/api/annotate/submit", json=body)
    assert r.status_code == status and message in r.get_json()["error"]


def test_not_json_and_oversized_posts(actions):
    c = actions.join("annotator")
    r = c.post("/api/annotate/submit", data="text=hello", content_type="application/x-www-form-urlencoded")
    assert r.status_code == 400 and r.get_json()["error"] == "send a JSON object"
    r = c.post("/api/annotate/submit", json={"assignment_id": 1, "text": "a" * 20000})
    assert r.status_code == 413 and "limit is 16 KB" in r.get_json()["error"]


def test_near_duplicates_of_the_same_target_are_refused(app, actions):
    first, second = actions.join("annotator"), actions.join("annotator")
    t1 = next_task(first)
    assert first.post("/api/annotate/submit", json={"assignment_id": t1["assignment_id"],
                      "text": "Grab the small red mug in the upper left box"}).status_code == 200
    t2 = next_task(second)
    assert t2["scene_id"] == t1["scene_id"] and t2["target_bbox"] == t1["target_bbox"]
    r = second.post("/api/annotate/submit", json={"assignment_id": t2["assignment_id"],
                    "text": "grab the small red mug in the upper-left box!"})
    assert r.status_code == 422 and "in your own words" in r.get_json()["error"]
    assert "Grab the small red mug" not in r.get_data(as_text=True)  # nobody sees others' text
    r = second.post("/api/annotate/submit", json={"assignment_id": t2["assignment_id"],
                    "text": "the mug beside the duck, please fetch it"})
    assert r.status_code == 200


def test_k_per_target_and_never_twice(app, actions):
    users = [actions.join("annotator") for _ in range(3)]
    seen = {}
    for i, c in enumerate(users):
        t = next_task(c)
        seen[i] = t
        c.post("/api/annotate/submit", json={"assignment_id": t["assignment_id"],
                                              "text": f"instruction number {i} for this thing"})
    # K_PER_TARGET = 2: two annotators share the first target, the third gets another one.
    keys = [(t["scene_id"], tuple(t["target_bbox"])) for t in seen.values()]
    assert keys[0] == keys[1] != keys[2]
    rows = actions.db().execute("SELECT target_id, COUNT(*) AS n FROM assignments GROUP BY target_id")
    assert max(r["n"] for r in rows) <= 2


def test_skip_with_reason_feeds_review(actions):
    c = actions.join("annotator")
    t = next_task(c)
    r = c.post("/api/annotate/skip", json={"assignment_id": t["assignment_id"], "reason": "sleepy"})
    assert r.status_code == 400 and "reason must be one of" in r.get_json()["error"]
    r = c.post("/api/annotate/skip", json={"assignment_id": t["assignment_id"], "reason": "wrong_box",
                                            "note": "<b>box</b> is off"})
    assert r.status_code == 200
    assert next_task(c)["assignment_id"] != t["assignment_id"]
    page = actions.admin().get("/admin/").get_data(as_text=True)
    assert "wrong_box" in page and "&lt;b&gt;box&lt;/b&gt; is off" in page


def test_expired_reservations_return_to_the_pool(app, actions):
    app.config["RESERVATION_S"] = -1  # every reservation is born expired
    a, b, c = (actions.join("annotator") for _ in range(3))
    ta, tb = next_task(a), next_task(b)
    tc = next_task(c)  # a's and b's expired tasks do not block c: all three may share a target
    assert (ta["scene_id"], ta["target_bbox"]) == (tc["scene_id"], tc["target_bbox"])
    assert a.post("/api/annotate/submit", json={"assignment_id": ta["assignment_id"],
                  "text": "the first description of it"}).status_code == 200
    assert b.post("/api/annotate/submit", json={"assignment_id": tb["assignment_id"],
                  "text": "another way to name this object"}).status_code == 200
    r = c.post("/api/annotate/submit", json={"assignment_id": tc["assignment_id"],
               "text": "a third wording for the target"})
    assert r.status_code == 409 and "expired" in r.get_json()["error"]


def test_quota_ends_the_session(app, actions):
    app.config["ANNOTATOR_QUOTA"] = 2
    c = actions.join("annotator")
    for i in range(2):
        t = next_task(c)
        c.post("/api/annotate/skip", json={"assignment_id": t["assignment_id"], "reason": "ambiguous"})
    assert next_task(c) == {"finished": True}


def test_unknown_image_and_unknown_route(actions):
    c = actions.join("annotator")
    r = c.get("/image/s999999")
    assert r.status_code == 404 and b"unknown scene" in r.data
    assert c.get("/nowhere").status_code == 404
    assert actions.app.test_client().get("/image/s000000").status_code == 401
