"""Subjects: consent, practice with feedback, scored trials by clicking, debrief.

The server is the source of truth.  Each answer is POSTed as it happens and stored once per
(session, trial index): the same answer sent again gets the stored result back, a different
answer for an answered trial is refused (409).  A reload resumes at the first unanswered trial.
"""
from __future__ import annotations

from flask import Blueprint, g, jsonify, redirect, render_template, request, url_for

from . import dataset_view
from .auth import require
from .db import get_db, immediate, iso_now
from .errors import ApiError
from .study import current_study, lookup, start_session

bp = Blueprint("trials", __name__)


def _session_row(db):
    return db.execute("SELECT * FROM sessions WHERE user_id = ?", (g.user["id"],)).fetchone()


@bp.route("/study/", methods=["GET", "POST"])
@require("subject")
def consent():
    db = get_db()
    if _session_row(db) is not None:
        return redirect(url_for("trials.run"))
    study = current_study(db)
    if study is None:
        raise ApiError(409, "no study is open yet: try again later")
    if request.method == "POST":
        if request.form.get("consent") != "yes":
            raise ApiError(400, "tick the box to give your consent, or close the page")
        start_session(db, dataset_view(), g.user["id"], study["id"])
        return redirect(url_for("trials.run"))
    return render_template("consent.html", study=study)


@bp.route("/study/run")
@require("subject")
def run():
    if _session_row(get_db()) is None:
        return redirect(url_for("trials.consent"))
    return render_template("trial.html")


def _started_session(db):
    sess = _session_row(db)
    if sess is None:
        raise ApiError(409, "give your consent first")
    return sess


def _first_unanswered(db, session_id: str):
    return db.execute("SELECT t.* FROM trial_items t LEFT JOIN responses r ON r.session_id = "
                      "t.session_id AND r.idx = t.idx WHERE t.session_id = ? AND r.idx IS NULL "
                      "ORDER BY t.idx LIMIT 1", (session_id,)).fetchone()


def _state(db, sess) -> dict:
    total = db.execute("SELECT COUNT(*) FROM trial_items WHERE session_id = ?",
                       (sess["id"],)).fetchone()[0]
    item = _first_unanswered(db, sess["id"])
    if item is None:
        return {"finished": True, "total": total}
    n_practice = db.execute("SELECT COUNT(*) FROM trial_items WHERE session_id = ? AND practice",
                            (sess["id"],)).fetchone()[0]
    text = lookup(db, dataset_view(), item["instruction_id"])["text"]
    scene = dataset_view().scenes[item["scene_id"]]
    # No boxes, no target, no model output: only what a subject may see.
    return {"finished": False, "idx": item["idx"], "total": total, "practice": bool(item["practice"]),
            "n_practice": n_practice, "instruction": text, "image_url": f"/image/{item['scene_id']}",
            "width": scene["width"], "height": scene["height"]}


@bp.route("/api/study/state")
@require("subject")
def api_state():
    db = get_db()
    return jsonify(_state(db, _started_session(db)))


def _number(data: dict, key: str, lo: float, hi: float) -> float:
    v = data.get(key)
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not lo <= v <= hi:
        raise ApiError(400, f"{key} must be a number from {lo} to {hi}")
    return float(v)


@bp.route("/api/study/answer", methods=["POST"])
@require("subject")
def api_answer():
    data = request.get_json(silent=True)
    if not isinstance(data, dict):
        raise ApiError(400, "send a JSON object")
    db = get_db()
    sess = _started_session(db)
    idx = data.get("idx")
    if not isinstance(idx, int) or isinstance(idx, bool):
        raise ApiError(400, "idx must be an integer")
    with immediate(db):
        item = db.execute("SELECT * FROM trial_items WHERE session_id = ? AND idx = ?",
                          (sess["id"], idx)).fetchone()
        if item is None:
            raise ApiError(404, f"unknown trial {idx}")
        scene = dataset_view().scenes[item["scene_id"]]
        x = _number(data, "x", 0, scene["width"])
        y = _number(data, "y", 0, scene["height"])
        rt = _number(data, "rt_ms", 0, 3_600_000)
        chosen = dataset_view().pick(item["scene_id"], x, y)
        correct = chosen == item["target_id"]
        old = db.execute("SELECT * FROM responses WHERE session_id = ? AND idx = ?",
                         (sess["id"], idx)).fetchone()
        if old is not None:
            if (old["click_x"], old["click_y"], old["rt_ms"]) != (x, y, rt):
                raise ApiError(409, f"trial {idx} is already answered")
        else:
            first = _first_unanswered(db, sess["id"])["idx"]
            if idx != first:
                raise ApiError(409, f"answer trial {first} first (trials go in order)")
            db.execute("INSERT INTO responses (session_id, idx, trial_id, chosen_target_id, "
                       "correct, rt_ms, click_x, click_y, created_at) VALUES (?, ?, ?, ?, ?, ?, "
                       "?, ?, ?)", (sess["id"], idx, f"t-{sess['id']}-{idx}", chosen, int(correct),
                                    rt, x, y, iso_now()))
        state = _state(db, sess)
        if state["finished"] and sess["finished_at"] is None:
            db.execute("UPDATE sessions SET finished_at = ? WHERE id = ?", (iso_now(), sess["id"]))
    reply = {"ok": True, "trial_id": f"t-{sess['id']}-{idx}", "next": state}
    if item["practice"]:  # feedback only while practising
        target = dataset_view().objects[(item["scene_id"], item["target_id"])]
        reply["feedback"] = {"correct": bool(correct), "target_bbox": target["bbox"]}
    return jsonify(reply)


@bp.route("/study/debrief")
@require("subject")
def debrief():
    db = get_db()
    sess = _session_row(db)
    if sess is None:
        return redirect(url_for("trials.consent"))
    if not _state(db, sess)["finished"]:
        return redirect(url_for("trials.run"))
    row = db.execute("SELECT COUNT(*) AS n, COALESCE(SUM(r.correct), 0) AS c FROM responses r "
                     "JOIN trial_items t ON t.session_id = r.session_id AND t.idx = r.idx "
                     "WHERE r.session_id = ? AND NOT t.practice", (sess["id"],)).fetchone()
    return render_template("debrief.html", n=row["n"], correct=row["c"])
