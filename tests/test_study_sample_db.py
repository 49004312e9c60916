"""`study sample` reads the people's instructions of an annotate database directly (read-only),
so a study on them needs no `annotate export` first; a database it cannot read says to export."""
from __future__ import annotations

import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from study.cli import main as study

SCHEMA = Path(__file__).resolve().parents[1] / "annotate" / "schema.sql"


def make_db(path: Path, ds: Path, reviews: list[str | None], split: str = "test") -> list[str]:
    """An annotate database with one instruction per object of the split's scenes, reviewed as
    ``reviews`` says in turn (None: a database from before reviews, without the column)."""
    scenes = [json.loads(x) for x in (ds / "scenes.jsonl").read_text().splitlines()]
    con = sqlite3.connect(path)
    con.executescript(SCHEMA.read_text())
    if None in reviews:  # an older database: the review column did not exist
        con.executescript("DROP TABLE instructions; CREATE TABLE instructions (id INTEGER "
                          "PRIMARY KEY, instruction_id TEXT, assignment_id INTEGER, target_id "
                          "INTEGER, user_id INTEGER, text TEXT, time_spent_ms REAL, "
                          "created_at TEXT);")
    con.execute("INSERT INTO users (id, kind, name, created_at) VALUES (1, 'annotator', 'a01', "
                "'2026-01-01T00:00:00Z')")
    ids, k = [], 0
    for sc in scenes:
        if sc["split"] != split:
            continue
        for o in sc["objects"]:
            k += 1
            con.execute("INSERT INTO targets (id, scene_id, object_id, source_id, split, "
                        "order_key) VALUES (?, ?, ?, ?, ?, ?)",
                        (k, sc["scene_id"], o["object_id"], o["source_id"], sc["split"], k))
            con.execute("INSERT INTO assignments (id, target_id, user_id, status, reserved_at, "
                        "expires_at) VALUES (?, ?, 1, 'done', 'x', 'x')", (k, k))
            iid = f"h-{k:012x}"
            review = reviews[(k - 1) % len(reviews)]
            cols = "id, instruction_id, assignment_id, target_id, user_id, text, time_spent_ms, " \
                   "created_at" + (", review" if review is not None else "")
            vals = [k, iid, k, k, 1, f"the thing number {k}", 1000.0, "2026-01-01T00:00:00Z"]
            con.execute(f"INSERT INTO instructions ({cols}) VALUES "
                        f"({', '.join('?' * (len(vals) + (review is not None)))})",
                        vals + ([review] if review is not None else []))
            ids.append((iid, review))
    con.commit()
    con.close()
    return ids


@pytest.fixture
def ds(ann_dataset, tmp_path):
    out = tmp_path / "ds"
    shutil.copytree(ann_dataset, out, ignore=shutil.ignore_patterns("studies", "predictions"))
    return out


def test_people_instructions_come_from_the_database_without_an_export(ds, capsys):
    ids = make_db(ds / "annotate.sqlite3", ds, ["accepted", "unreviewed", "rejected"])
    ok = sorted(i for i, r in ids if r != "rejected")
    before = (ds / "instructions.jsonl").read_bytes()
    assert study(["sample", str(ds), "--origin", "human", "--n", str(len(ok)),
                  "--practice", "0", "--name", "people"]) == 0
    out = capsys.readouterr().out
    sample = json.loads((ds / "studies" / "people.json").read_text())
    assert sample["items"] == ok  # every accepted and unreviewed one, no rejected one
    assert sample["pool_sources"] == {"instructions_jsonl": 0, "annotate_db": len(ok)}
    assert f"{len(ok)} of the pool's instructions were read from the annotate database" in out
    assert "annotate export" in out
    assert (ds / "instructions.jsonl").read_bytes() == before  # read-only


def test_a_database_without_reviews_and_an_explicit_path(ds, tmp_path):
    db = tmp_path / "elsewhere.sqlite3"
    ids = make_db(db, ds, [None])
    assert len(ids) >= 2  # one instruction per object of the test split's scenes
    assert study(["sample", str(ds), "--db", str(db), "--origin", "human", "--n",
                  str(len(ids) - 1), "--practice", "1", "--name", "old-db"]) == 0
    sample = json.loads((ds / "studies" / "old-db.json").read_text())
    assert set(sample["items"]) | set(sample["practice"]) <= {i for i, _ in ids}
    assert study(["sample", str(ds), "--db", "none", "--origin", "human", "--n", "2",
                  "--name", "no-db"]) == 2  # instructions.jsonl alone has no human ones


def test_an_unreadable_database_says_to_export_first(ds, capsys):
    (ds / "annotate.sqlite3").write_bytes(b"this is not a database at all" * 100)
    assert study(["sample", str(ds), "--name", "x"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "cannot read the annotate database" in err and f"annotate export {ds}` first" in err
    assert not (ds / "studies" / "x.json").exists()
    assert study(["sample", str(ds), "--db", "none", "--n", "3", "--practice", "0",
                  "--name", "x"]) == 0
