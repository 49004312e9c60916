"""Versioned worlds: `--world v1` regenerates the datasets made before worlds existed byte for byte,
on both layouts; the manifest records the world; a manifest from before worlds reads as v1."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from conftest import run_subprocess

from scenegen.config import ConfigError, GenConfig, from_manifest
from scenegen.worlds import DEFAULT_WORLD, WORLDS

FIXTURE = Path(__file__).parent / "fixtures" / "world_v1.json"


def _digests(folder: Path) -> dict[str, str]:
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*")) if f.is_file() and f.name != "dataset.json"}


@pytest.mark.parametrize("layout", ["boxes", "room"])
def test_world_v1_is_byte_identical_to_before_worlds(tmp_path, layout):
    # The command of the fixture's "made_by", run as a user would: console script, relative --out.
    expected = json.loads(FIXTURE.read_text())["digests"][layout]
    r = run_subprocess("--scenes", "3", "--layout", layout, "--seed", "75", "--width", "320",
                       "--height", "240", "--out", layout, "--workers", "1", "--quiet",
                       "--world", "v1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    got = _digests(tmp_path / layout)
    assert sorted(got) == sorted(expected)
    changed = [name for name in expected if got[name] != expected[name]]
    assert not changed, f"world v1 output changed: {changed}"
    manifest = json.loads((tmp_path / layout / "dataset.json").read_text())
    assert manifest["config"]["world"] == "v1" and manifest["world"]["name"] == "v1"
    assert "world v1; built-in, 19 categories" in r.stderr


def test_the_default_world_is_recorded(tmp_path):
    r = run_subprocess("--scenes", "1", "--layout", "room", "--width", "160", "--height", "120",
                       "--out", "ds", "--workers", "1", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    manifest = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    assert manifest["config"]["world"] == DEFAULT_WORLD == manifest["world"]["name"]
    assert manifest["config"]["room_objects"] == list(WORLDS[DEFAULT_WORLD].room_objects)
    record = json.loads((tmp_path / "ds" / "scenes.jsonl").read_text().splitlines()[0])
    assert record["world"] == DEFAULT_WORLD
    assert all(o["colors"] and o["model"] for o in record["objects"])
    assert f"world {DEFAULT_WORLD}; world {DEFAULT_WORLD} catalogue:" in r.stderr


def test_a_manifest_from_before_worlds_resumes_as_v1(tmp_path):
    args = ["--scenes", "2", "--layout", "boxes", "--seed", "5", "--width", "160", "--height",
            "120", "--box-objects", "3-4", "--out", "old", "--workers", "1", "--quiet"]
    assert run_subprocess(*args, "--world", "v1", cwd=tmp_path).returncode == 0
    path = tmp_path / "old" / "dataset.json"
    manifest = json.loads(path.read_text())
    del manifest["config"]["world"]  # as scenegen wrote it before worlds existed
    path.write_text(json.dumps(manifest))
    before = _digests(tmp_path / "old")
    # Asking for more scenes of it in v1 resumes it ...
    args[1] = "3"
    r = run_subprocess(*args, "--world", "v1", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    after = _digests(tmp_path / "old")
    assert all(after[k] == v for k, v in before.items() if k != "scenes.jsonl")
    assert len(after) == len(before) + 2  # one more image and mask
    # ... and in the default world it is refused, in one line that names the world.
    args[1] = "4"
    r = run_subprocess(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert "world='v1'" in r.stderr and "Traceback" not in r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("scenegen: error:")]
    assert len(errors) == 1 and "world" in errors[0]


def test_config_reads_a_world_and_its_defaults():
    assert from_manifest({"layout": "room", "scenes": 3}).world == "v1"
    v1, v2 = GenConfig(world="v1"), GenConfig(world="v2")
    assert v1.room_objects == WORLDS["v1"].room_objects == (2, 5)
    assert v2.room_objects == WORLDS["v2"].room_objects
    assert GenConfig(world="v2", room_objects=(3, 4)).room_objects == (3, 4)
    with pytest.raises(ConfigError, match="world must be one of v1, v2"):
        GenConfig(world="v9")


def test_a_bad_world_is_one_line(tmp_path):
    r = run_subprocess("--world", "v9", "--out", "x", cwd=tmp_path)
    assert r.returncode == 2 and "invalid choice: 'v9'" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "x").exists()
