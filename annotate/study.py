"""Human-performance studies: the item sample (fixed per study, seeded) and each subject's own
order (seeded per session), as the paper's protocol needs: N subjects on the same items."""
from __future__ import annotations

import json
import secrets

import numpy as np

from .data import DatasetView
from .db import immediate, iso_now

ORIGINS = ("template", "human", "imported", "any")


def instruction_pool(db, view: DatasetView) -> dict[str, dict]:
    """Dataset instructions plus the ones written in this app, by id."""
    pool = dict(view.instructions)
    for r in db.execute("SELECT i.instruction_id, i.text, t.scene_id, t.object_id, t.split FROM "
                        "instructions i JOIN targets t ON t.id = i.target_id"):
        pool[r["instruction_id"]] = {"instruction_id": r["instruction_id"], "text": r["text"],
                                     "scene_id": r["scene_id"], "target_id": r["object_id"],
                                     "origin": "human", "split": r["split"], "unique": None}
    return pool


def lookup(db, view: DatasetView, instruction_id: str) -> dict:
    """One instruction by id, from the dataset or this app's database."""
    if instruction_id in view.instructions:
        return view.instructions[instruction_id]
    r = db.execute("SELECT i.text, t.scene_id, t.object_id, t.split FROM instructions i JOIN "
                   "targets t ON t.id = i.target_id WHERE i.instruction_id = ?",
                   (instruction_id,)).fetchone()
    return {"instruction_id": instruction_id, "text": r["text"], "scene_id": r["scene_id"],
            "target_id": r["object_id"], "origin": "human", "split": r["split"]}


def create_study(db, view: DatasetView, name: str, split: str, origin: str, n_trials: int,
                 n_practice: int, n_catch: int, seed: int) -> int:
    if origin not in ORIGINS:
        raise ValueError(f"origin must be one of {', '.join(ORIGINS)}, got {origin!r}")
    if split not in ("train", "val", "test"):
        raise ValueError(f"split must be train, val or test, got {split!r}")
    if n_trials < 1 or n_practice < 0 or not 0 <= n_catch <= n_trials:
        raise ValueError("need n_trials >= 1, n_practice >= 0 and 0 <= n_catch <= n_trials")
    pool = instruction_pool(db, view)
    eligible = sorted(i for i, r in pool.items() if r["split"] == split
                      and r["scene_id"] in view.scenes
                      and (origin == "any" or r["origin"] == origin))
    if len(eligible) < n_trials + n_practice:
        raise ValueError(f"only {len(eligible)} {origin} instructions in split {split}; the study "
                         f"needs {n_trials} trials + {n_practice} practice")
    rng = np.random.default_rng([seed, 0x57D])
    chosen = [eligible[i] for i in rng.permutation(len(eligible))[: n_trials + n_practice]]
    return _insert_study(db, pool, name, split, origin, chosen[n_practice:], chosen[:n_practice],
                         n_catch, seed)


def create_study_from_sample(db, view: DatasetView, sample: dict, n_catch: int) -> int:
    """Open a study on the items of a ``study sample`` file (``study.samplefile``)."""
    pool = instruction_pool(db, view)
    unknown = [i for i in sample["items"] + sample["practice"]
               if i not in pool or pool[i]["scene_id"] not in view.scenes]
    if unknown:
        raise ValueError(f"the sample names {len(unknown)} instructions this dataset lacks, "
                         f"e.g. {', '.join(unknown[:3])}")
    if not 0 <= n_catch <= len(sample["items"]):
        raise ValueError(f"need 0 <= catch <= {len(sample['items'])} items, got {n_catch}")
    return _insert_study(db, pool, sample["name"], sample["split"], sample.get("origin", "any"),
                         list(sample["items"]), list(sample["practice"]), n_catch,
                         int(sample["seed"]))


def _insert_study(db, pool: dict, name: str, split: str, origin: str, items: list[str],
                  practice: list[str], n_catch: int, seed: int) -> int:
    # Catch trials: items whose instruction is known to fit its target alone (resolver-checked).
    clear = [i for i in items if pool[i].get("unique") is True]
    catch = sorted(clear[:n_catch])
    with immediate(db):
        cur = db.execute("INSERT INTO studies (name, split, origin, n_trials, n_practice, n_catch,"
                         " seed, items_json, practice_json, catch_json, created_at) VALUES "
                         "(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                         (name, split, origin, len(items), len(practice), len(catch), seed,
                          json.dumps(items), json.dumps(practice), json.dumps(catch), iso_now()))
    return cur.lastrowid


def current_study(db):
    return db.execute("SELECT * FROM studies ORDER BY id DESC LIMIT 1").fetchone()


def start_session(db, view: DatasetView, user_id: int, study_id: int) -> str:
    """Create the subject's session with its own seeded order (idempotent per subject)."""
    with immediate(db):
        row = db.execute("SELECT id FROM sessions WHERE user_id = ?", (user_id,)).fetchone()
        if row:
            return row["id"]
        study = db.execute("SELECT * FROM studies WHERE id = ?", (study_id,)).fetchone()
        sid = secrets.token_hex(8)
        seed = int(np.random.SeedSequence([study["seed"], user_id]).generate_state(1)[0])
        rng = np.random.default_rng(seed)
        practice = json.loads(study["practice_json"])
        items = json.loads(study["items_json"])
        catch = set(json.loads(study["catch_json"]))
        order = ([(i, True) for i in (practice[j] for j in rng.permutation(len(practice)))]
                 + [(i, False) for i in (items[j] for j in rng.permutation(len(items)))])
        pool = instruction_pool(db, view)
        db.execute("INSERT INTO sessions (id, study_id, user_id, seed, consent_at, created_at) "
                   "VALUES (?, ?, ?, ?, ?, ?)", (sid, study_id, user_id, seed, iso_now(), iso_now()))
        db.executemany("INSERT INTO trial_items (session_id, idx, instruction_id, scene_id, "
                       "target_id, practice, catch) VALUES (?, ?, ?, ?, ?, ?, ?)",
                       [(sid, k, iid, pool[iid]["scene_id"], pool[iid]["target_id"], int(pr),
                         int(iid in catch and not pr)) for k, (iid, pr) in enumerate(order)])
    return sid
