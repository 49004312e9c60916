"""Every bad input gets a 4xx with a clear message: JSON for the API, a page otherwise."""
from __future__ import annotations

from flask import jsonify, render_template, request
from flask_wtf.csrf import CSRFError
from werkzeug.exceptions import HTTPException


class ApiError(Exception):
    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status, self.message = status, message


def _wants_json() -> bool:
    return request.path.startswith("/api/") or request.is_json


def _reply(status: int, message: str):
    if _wants_json():
        return jsonify({"error": message, "status": status}), status
    return render_template("error.html", status=status, message=message), status


def register(app) -> None:
    @app.errorhandler(ApiError)
    def api_error(e: ApiError):
        return _reply(e.status, e.message)

    @app.errorhandler(CSRFError)
    def csrf_error(e: CSRFError):
        return _reply(400, f"security token missing or invalid ({e.description}); reload the page")

    @app.errorhandler(413)
    def too_large(e):
        limit = app.config["MAX_CONTENT_LENGTH"]
        return _reply(413, f"request too large: the limit is {limit // 1024} KB")

    @app.errorhandler(HTTPException)
    def http_error(e: HTTPException):
        return _reply(e.code or 500, e.description or e.name)
