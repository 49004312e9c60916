"""The committed free-form instruction sets (benchmarks/freeform/): team-written, on scenes that
their documented scenegen commands make again, dev and train on different scenes, and each
record a valid instruction of the dataset contract that names a real object of its scene."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from scenegen.cli import main as scenegen
from scenegen.dataset import Dataset, validate_instruction

FREEFORM = Path(__file__).resolve().parents[1] / "benchmarks" / "freeform"
# The sets were written on world v1's scenes: their commands pin it, and stay valid with it.
COMMAND = re.compile(r"`scenegen (--scenes \d+ --world v1 --layout \w+ --seed \d+) "
                     r"--out data/freeform-(\w+)`")


def commands() -> dict[str, list[str]]:
    text = (FREEFORM / "README.md").read_text()
    return {part: args.split() for args, part in COMMAND.findall(text)}


def records(part: str) -> list[dict]:
    return [json.loads(line) for line in (FREEFORM / f"{part}.jsonl").read_text().splitlines()]


def test_both_parts_are_documented_with_their_seeds():
    found = commands()
    assert set(found) == {"dev", "train"}
    assert found["dev"][found["dev"].index("--seed") + 1] != \
        found["train"][found["train"].index("--seed") + 1]


@pytest.mark.parametrize("part", ["dev", "train"])
def test_every_record_is_a_team_written_contract_instruction(part):
    rows = records(part)
    assert rows, f"{part}.jsonl is empty"
    for n, r in enumerate(rows, 1):
        validate_instruction(r, f"{part}.jsonl", n)
        assert r["origin"] == "human" and r["writer"] == "team"
        assert re.fullmatch(r"team\d+", r["annotator"])
    assert len({r["instruction_id"] for r in rows}) == len(rows)
    assert len({(r["scene_id"], r["target_id"]) for r in rows}) == len(rows)  # k = 1


@pytest.mark.parametrize("part", ["dev", "train"])
def test_the_documented_command_makes_the_scenes_the_records_name(part, tmp_path):
    """Shard 0 of 16 of the documented command is byte-identical to the same scenes of the whole
    run, so 10 regenerated scenes check the records that fall on them."""
    out = tmp_path / part
    assert scenegen([*commands()[part], "--out", str(out), "--shard", "0/16", "--quiet",
                     "--workers", "1"]) == 0
    scenes = Dataset(out).scene_index()
    mine = [r for r in records(part) if r["scene_id"] in scenes]
    assert len(mine) >= 5
    for r in mine:
        objects = {o["object_id"]: o for o in scenes[r["scene_id"]]["objects"]}
        assert r["target_id"] in objects, r["instruction_id"]
        assert objects[r["target_id"]]["source_id"] == r["source_id"]
        assert scenes[r["scene_id"]]["split"] == r["split"]


def test_the_dev_part_is_large_enough_and_covers_both_layouts(tmp_path):
    rows = records("dev")
    scenes = {r["scene_id"] for r in rows}
    assert len(rows) >= 400 and len(scenes) >= 150
    # scene ids are s000000 ...: the mixed layout draws rooms and boxes from each scene's seed,
    # so both show among the regenerated shard's scenes
    out = tmp_path / "dev"
    assert scenegen([*commands()["dev"], "--out", str(out), "--shard", "1/16", "--quiet",
                     "--workers", "1"]) == 0
    layouts = {s["layout"] for s in Dataset(out).scenes() if s["scene_id"] in scenes}
    assert layouts == {"boxes", "room"}


def test_the_train_part_is_large_enough():
    rows = records("train")
    assert len(rows) >= 400 and len({r["scene_id"] for r in rows}) >= 150
