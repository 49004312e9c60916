"""``annotate`` command line: serve a dataset with waitress, export, admin and study set-up.

    annotate serve DATASET [--db PATH --host 127.0.0.1 --port 8000 --threads 8]
    annotate export DATASET [--db PATH]
    annotate create-admin DATASET --username NAME [--db PATH]   (password on stdin or prompted)
    annotate invite DATASET --kind annotator|subject [--uses N --label L]
    annotate study DATASET [--split val --origin any --trials 200 --practice 5 --catch 10 --seed 0]
    annotate study DATASET --items DATASET/studies/NAME.json [--catch 10]   (a `study sample`)
    annotate studies DATASET | close-study DATASET --study ID | withdraw DATASET --participant p07
    annotate settings DATASET [--k K --quota Q --flag-m M --flag-n N]   (quality control)
"""
from __future__ import annotations

import argparse
import getpass
import sqlite3
import sys

from scenegen.dataset import DatasetError


def _app(args):
    from . import create_app
    return create_app({"DATASET": args.dataset, "DATABASE": args.db,
                       "REBIND": getattr(args, "rebind", False),
                       "SECRET_FILE": getattr(args, "secret_file", None),
                       "SESSION_COOKIE_SECURE": getattr(args, "secure_cookies", False),
                       "TRUSTED_PROXIES": getattr(args, "trusted_proxies", 0)})


def _with_db(app, fn):
    from .db import connect
    conn = connect(app.config["DATABASE"])
    try:
        return fn(conn)
    finally:
        conn.close()


def cmd_serve(args) -> int:
    from .server import make_server
    app = _app(args)
    # Behind a trusted proxy every connection comes from the proxy: the proxy caps clients.
    per_client = 0 if args.trusted_proxies else args.per_client_limit
    try:
        server = make_server(app, args.host, args.port, args.threads, args.connection_limit,
                             per_client, behind_proxy=args.trusted_proxies > 0)
    except OSError as e:
        raise ValueError(f"cannot listen on {args.host}:{args.port}: {e.strerror or e}") from None
    print(f"annotate: serving {args.dataset} on http://{args.host}:{args.port}/ "
          f"(database {app.config['DATABASE']})", flush=True)
    # Ctrl+C stops the server whatever its parent left it: a SIGINT that a launcher ignored or
    # blocked (both are inherited across exec) is taken back before serving.
    import signal
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    try:
        server.run()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


def cmd_export(args) -> int:
    from .export import export_to_dataset
    app = _app(args)
    view = app.extensions["fetchlab_dataset"]
    r = _with_db(app, lambda db: export_to_dataset(db, view, app.config))
    print(f"annotate export: {r['instructions']} instructions and {r['trials']} trials written to "
          f"{args.dataset} (kept {r['kept_instructions']} instructions and {r['kept_trials']} "
          f"trials from elsewhere)")
    return 0


def cmd_create_admin(args) -> int:
    from .auth import create_admin
    app = _app(args)
    password = sys.stdin.readline().rstrip("\n") if not sys.stdin.isatty() else \
        getpass.getpass("password for %s: " % args.username)
    _with_db(app, lambda db: create_admin(db, args.username, password))
    print(f"annotate: admin {args.username!r} can log in at /login")
    return 0


def cmd_invite(args) -> int:
    from .auth import create_invite
    app = _app(args)
    code = _with_db(app, lambda db: create_invite(db, args.kind, args.uses, args.label,
                                                  team=args.team))
    print(f"/join/{code}")
    return 0


def cmd_study(args) -> int:
    from .cli_studies import cmd_study as open_study  # texts, completion, platform link
    return open_study(args)


def _int_in(lo: int, hi: int | None = None):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(
                f"must be {lo} or more, got {v}" if hi is None else f"must be {lo} to {hi}, got {v}")
        return v
    return parse


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="annotate", allow_abbrev=False,
                                 description="The fetchlab annotation and trials app.")
    sub = ap.add_subparsers(dest="command", required=True)

    def add(name, fn, help_):
        p = sub.add_parser(name, help=help_, allow_abbrev=False)
        p.add_argument("dataset", help="dataset folder")
        p.add_argument("--db", help="SQLite file (default DATASET/annotate.sqlite3)")
        p.add_argument("--rebind", action="store_true",
                       help="accept the dataset's changed scenes.jsonl as this database's, after "
                            "the dataset grew (default: refuse a changed dataset)")
        p.set_defaults(fn=fn)
        return p

    p = add("serve", cmd_serve, "serve the app with waitress")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on; 0.0.0.0 for every interface (default %(default)s)")
    p.add_argument("--port", type=_int_in(1, 65535), default=8000,
                   help="TCP port, 1 to 65535 (default %(default)s)")
    p.add_argument("--threads", type=_int_in(1, 256), default=8,
                   help="waitress worker threads (default %(default)s)")
    p.add_argument("--connection-limit", type=_int_in(1), default=1000, dest="connection_limit",
                   help="most open connections before new ones wait (default %(default)s)")
    p.add_argument("--per-client-limit", type=_int_in(0), default=200, dest="per_client_limit",
                   help="most open connections from one client address; more are closed at "
                        "once, so one client cannot starve the rest; 0 = no cap, and none behind "
                        "--trusted-proxies (default %(default)s)")
    p.add_argument("--secure-cookies", action="store_true", dest="secure_cookies",
                   help="send the session cookie over HTTPS only, as behind a TLS reverse proxy "
                        "(default: off, for plain http on a lab network)")
    p.add_argument("--trusted-proxies", type=_int_in(0, 5), default=0, dest="trusted_proxies",
                   help="how many reverse proxies in front set X-Forwarded-For/-Proto/-Host "
                        "(werkzeug ProxyFix); 0 trusts no such header (default %(default)s)")
    p.add_argument("--secret-file", dest="secret_file",
                   help="file with the key that signs session cookies, made with mode 0600 if "
                        "missing; FETCHLAB_SECRET_KEY in the environment overrides it (default "
                        "~/.config/fetchlab/annotate-secret-key)")
    add("export", cmd_export, "write instructions.jsonl and trials.jsonl into the dataset")
    p = add("create-admin", cmd_create_admin, "create an admin or reset its password")
    p.add_argument("--username", required=True, help="the admin's log-in name (required)")
    p = add("invite", cmd_invite, "create an invite link")
    p.add_argument("--kind", required=True, choices=["annotator", "subject"],
                   help="who the link is for: annotators write, subjects take trials (required)")
    p.add_argument("--uses", type=int, default=1,
                   help="how many people may join with the link (default %(default)s)")
    p.add_argument("--label", default="",
                   help="a note shown beside the link on the dashboard (default: none)")
    p.add_argument("--team", action="store_true",
                   help="for the project team's own writers: their codes are team01, ... and "
                        "their instructions are exported with writer \"team\" (default: "
                        "recruited participants, a01, ...)")
    p = add("study", cmd_study, "open a human-performance study")
    p.add_argument("--name", help="the study's name, unique in the database (default: study, "
                                  "or study-2, study-3, ... when taken)")
    p.add_argument("--split", default="test", choices=["train", "val", "test"],
                   help="split the trials are drawn from, as study sample and mtcm predict "
                        "(default %(default)s)")
    p.add_argument("--origin", default="any", choices=["template", "human", "imported", "any"],
                   help="only instructions of this origin (default %(default)s)")
    p.add_argument("--trials", type=int, default=200,
                   help="scored trials per subject (default %(default)s)")
    p.add_argument("--practice", type=int, default=5,
                   help="practice trials with feedback before the scored ones (default %(default)s)")
    p.add_argument("--catch", type=int, default=10,
                   help="of the trials, how many are catch trials: clear, resolver-checked "
                        "instructions (default %(default)s)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the item draw and of each subject's order (default %(default)s)")
    p.add_argument("--items", help="a `study sample` file: its items, practice, split and seed "
                                    "replace --trials/--practice/--split/--seed (default: none)")
    # -- more study and participant commands go here
    from .cli_studies import add_study_commands, add_study_options
    add_study_options(p)  # the `study` parser's texts, completion and platform
    add_study_commands(add)  # annotate studies, close-study, withdraw
    # -- quality-control commands go here
    from .qc_cli import add_quality_commands
    add_quality_commands(add)  # annotate settings
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.fn(args)
    except (DatasetError, ValueError) as e:
        print(f"annotate: error: {e}", file=sys.stderr)
        return 2
    except sqlite3.Error as e:
        print(f"annotate: error: {_db_path(args)}: {_db_problem(e)}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"annotate: error: {e.filename or args.dataset}: {e.strerror or e}", file=sys.stderr)
        return 2


def _db_path(args) -> str:
    from pathlib import Path
    return str(Path(args.db).resolve() if args.db else Path(args.dataset).resolve()
               / "annotate.sqlite3")


def _db_problem(e: sqlite3.Error) -> str:
    text = str(e)
    if "not a database" in text or "malformed" in text:
        return f"{text}: the file is no annotate database or is damaged (restore a backup, or " \
               f"give another with --db)"
    if "readonly" in text or "unable to open" in text:
        return f"{text}: check that the file and its folder are writable by this user"
    return text


if __name__ == "__main__":
    sys.exit(main())
