"""Admin login with a password hash; annotators and subjects join with an invite code."""
from __future__ import annotations

import functools
import secrets

from flask import (Blueprint, g, redirect, render_template, request, session, url_for)
from werkzeug.security import check_password_hash, generate_password_hash

from .db import get_db, immediate, iso_now
from .errors import ApiError

bp = Blueprint("auth", __name__)
PREFIX = {"annotator": "a", "subject": "p"}


@bp.before_app_request
def load_user():
    uid = session.get("user_id")
    g.user = None
    if uid is not None:
        g.user = get_db().execute("SELECT * FROM users WHERE id = ?", (uid,)).fetchone()


def require(kind: str):
    """Route decorator: only a logged-in user of this kind gets in."""

    def deco(view):
        @functools.wraps(view)
        def wrapped(*args, **kw):
            if g.user is None:
                if request.path.startswith("/api/"):
                    raise ApiError(401, "not logged in: open your invite link first")
                if kind == "admin":
                    return redirect(url_for("auth.login", next=request.path))
                return redirect(url_for("auth.join"))
            if g.user["kind"] != kind:
                raise ApiError(403, f"this page is for {kind}s")
            return view(*args, **kw)
        return wrapped

    return deco


def create_admin(db, username: str, password: str) -> None:
    if len(password) < 8:
        raise ValueError("the admin password needs at least 8 characters")
    with immediate(db):
        row = db.execute("SELECT id, kind FROM users WHERE name = ?", (username,)).fetchone()
        if row and row["kind"] != "admin":
            raise ValueError(f"{username!r} is a participant code, not an admin")
        if row:
            db.execute("UPDATE users SET password_hash = ? WHERE id = ?",
                       (generate_password_hash(password), row["id"]))
        else:
            db.execute("INSERT INTO users (kind, name, password_hash, created_at) VALUES "
                       "('admin', ?, ?, ?)", (username, generate_password_hash(password), iso_now()))


def create_invite(db, kind: str, max_uses: int = 1, label: str = "",
                  study_id: int | None = None) -> str:
    if kind not in PREFIX:
        raise ValueError(f"invite kind must be annotator or subject, got {kind!r}")
    if not isinstance(max_uses, int) or not 1 <= max_uses <= 10_000:
        raise ValueError("max_uses must be an integer from 1 to 10000")
    code = secrets.token_urlsafe(9)
    with immediate(db):
        db.execute("INSERT INTO invites (code, kind, label, max_uses, study_id, created_at) "
                   "VALUES (?, ?, ?, ?, ?, ?)", (code, kind, label[:100], max_uses, study_id,
                                                 iso_now()))
    return code


def redeem(db, code: str):
    """Create the participant for one use of an invite; 404/410 for unknown or used-up codes."""
    with immediate(db):
        inv = db.execute("SELECT * FROM invites WHERE code = ?", (code,)).fetchone()
        if inv is None:
            raise ApiError(404, "unknown invite code: check the link you were sent")
        if inv["uses"] >= inv["max_uses"]:
            raise ApiError(410, "this invite has been used up: ask for a new one")
        n = db.execute("SELECT COUNT(*) FROM users WHERE kind = ?", (inv["kind"],)).fetchone()[0]
        name = f"{PREFIX[inv['kind']]}{n + 1:02d}"
        cur = db.execute("INSERT INTO users (kind, name, invite_code, created_at) VALUES "
                         "(?, ?, ?, ?)", (inv["kind"], name, code, iso_now()))
        db.execute("UPDATE invites SET uses = uses + 1 WHERE code = ?", (code,))
    return cur.lastrowid, inv["kind"]


@bp.route("/")
def index():
    if g.user is None:
        return redirect(url_for("auth.join"))
    return redirect({"admin": url_for("admin.dashboard"), "annotator": url_for("annotation.intro"),
                     "subject": url_for("trials.consent")}[g.user["kind"]])


@bp.route("/join", methods=["GET", "POST"])
def join():
    if request.method == "POST":
        code = (request.form.get("code") or "").strip()
        if not code:
            raise ApiError(400, "enter the invite code you were sent")
        return redirect(url_for("auth.join_code", code=code))
    return render_template("join.html", code=None)


@bp.route("/join/<code>", methods=["GET", "POST"])
def join_code(code: str):
    db = get_db()
    if request.method == "GET":
        inv = db.execute("SELECT kind, uses, max_uses FROM invites WHERE code = ?", (code,)).fetchone()
        if inv is None:
            raise ApiError(404, "unknown invite code: check the link you were sent")
        return render_template("join.html", code=code, invite=inv)
    user_id, kind = redeem(db, code)
    session.clear()
    session["user_id"] = user_id
    return redirect(url_for("annotation.intro") if kind == "annotator" else url_for("trials.consent"))


@bp.route("/login", methods=["GET", "POST"])
def login():
    error = None
    if request.method == "POST":
        user = get_db().execute("SELECT * FROM users WHERE name = ? AND kind = 'admin'",
                                (request.form.get("username", ""),)).fetchone()
        if user is None or not check_password_hash(user["password_hash"] or "",
                                                   request.form.get("password", "")):
            error = "wrong user name or password"
        else:
            session.clear()
            session["user_id"] = user["id"]
            target = request.args.get("next", "")
            return redirect(target if target.startswith("/admin") else url_for("admin.dashboard"))
    return render_template("login.html", error=error), (401 if error else 200)


@bp.route("/logout", methods=["POST"])
def logout():
    session.clear()
    return redirect(url_for("auth.join"))
