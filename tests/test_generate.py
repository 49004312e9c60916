"""The run as a whole: determinism, resume after a kill, shards, and the output folder."""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import SMALL, run_subprocess

from scenegen.dataset import Dataset, validate_dataset


def digest(folder: Path) -> dict[str, str]:
    """Hashes of scenes.jsonl and every image and mask: what 'byte-identical' compares."""
    files = [folder / "scenes.jsonl", *sorted((folder / "images").glob("*.png")),
             *sorted((folder / "masks").glob("*.png"))]
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest() for f in files}


def test_same_seed_same_bytes_across_processes_and_worker_counts(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    args = ["--scenes", "6", "--layout", "mixed", "--seed", "11", *SMALL]
    for out, workers in ((a, 1), (b, 2)):
        r = run_subprocess(*args, "--out", out, "--workers", workers)
        assert r.returncode == 0, r.stderr
    assert digest(a) == digest(b)
    assert len(digest(a)) == 13
    r = run_subprocess("--scenes", "6", "--layout", "mixed", "--seed", "12", *SMALL,
                       "--out", c, "--workers", "2")
    assert r.returncode == 0
    assert digest(c)["scenes.jsonl"] != digest(a)["scenes.jsonl"]


def test_seed_and_config_are_written_into_the_output(small_dataset):
    ds = Dataset(small_dataset)
    m = ds.manifest
    assert m["base_seed"] == 7 and m["config"]["seed"] == 7
    assert m["config"]["layout"] == "mixed" and m["config"]["width"] == 200
    assert m["generator"] == {"name": "scenegen", "version": "0.1.0"}
    assert m["complete"] is True
    seeds = [s["seed"] for s in ds.scenes()]
    assert len(set(seeds)) == len(seeds)


def test_splits_are_exact_and_stable_under_extension(cli, tmp_path):
    out = tmp_path / "grow"
    assert cli("--scenes", 10, "--out", out, "--workers", 1, *SMALL).code == 0
    first = {s["scene_id"]: s["split"] for s in Dataset(out).scenes()}
    assert sorted(first.values()).count("train") == 8
    assert cli("--scenes", 20, "--out", out, "--workers", 2, *SMALL).code == 0
    grown = Dataset(out)
    second = {s["scene_id"]: s["split"] for s in grown.scenes()}
    assert {k: second[k] for k in first} == first  # old scenes keep their split
    assert grown.manifest["splits"] == {"train": 16, "val": 2, "test": 2}
    assert validate_dataset(out) == []


def test_resume_after_kill_equals_a_clean_run(tmp_path):
    args = ["--scenes", "30", "--seed", "5", "--workers", "2", *SMALL]
    clean = tmp_path / "clean"
    assert run_subprocess(*args, "--out", clean).returncode == 0
    killed = tmp_path / "killed"
    exe = Path(sys.executable).with_name("scenegen")
    proc = subprocess.Popen([str(exe), *args, "--out", str(killed)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = killed / "scenes.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline:
        if log.exists() and log.read_bytes().count(b"\n") >= 6:
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the main process and its workers, mid-run
    proc.wait()
    lines = log.read_bytes().split(b"\n")
    for line in lines[:-1]:
        json.loads(line)  # every complete line is a whole record
    assert 6 <= len(lines) - 1 < 30
    r = run_subprocess(*args, "--out", killed)
    assert r.returncode == 0, r.stderr
    assert digest(killed) == digest(clean)
    assert validate_dataset(killed) == []
    assert not list(killed.rglob(".*.tmp"))


def test_resume_repairs_a_torn_line_and_remakes_missing_images(cli, tmp_path):
    out = tmp_path / "d"
    assert cli("--scenes", 8, "--out", out, "--workers", 1, *SMALL).code == 0
    before = digest(out)
    log = out / "scenes.jsonl"
    data = log.read_bytes().splitlines(keepends=True)
    log.write_bytes(b"".join(data[:5]) + data[5][:40])  # torn write of scene 5
    (out / "images" / "s000002.png").unlink()  # image lost: scene 2 must be made again
    r = cli("--scenes", 8, "--out", out, "--workers", 1, *SMALL)
    assert r.code == 0
    assert "incomplete last line" in r.err
    assert "made 4" in r.out  # scenes 2, 5, 6, 7
    assert digest(out) == before


def test_resume_refuses_a_different_config(cli, tmp_path):
    out = tmp_path / "d"
    assert cli("--scenes", 2, "--out", out, *SMALL).code == 0
    r = cli("--scenes", 2, "--out", out, *SMALL, "--seed", "9")
    assert r.code == 2 and "generated with seed=0, this run asks for seed=9" in r.err
    r = cli("--scenes", 1, "--out", out, *SMALL)
    assert r.code == 2 and "ask for at least 2" in r.err
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "notes.txt").write_text("mine")
    r = cli("--scenes", 1, "--out", stray, *SMALL)
    assert r.code == 2 and "is not empty and holds no dataset.json" in r.err
    assert (stray / "notes.txt").read_text() == "mine"


def test_shards_merged_equal_a_single_run(cli, tmp_path):
    args = ["--scenes", "9", "--layout", "mixed", "--seed", "4", "--workers", "1", *SMALL]
    assert cli(*args, "--out", tmp_path / "single").code == 0
    shards = []
    for k in range(3):
        shards.append(tmp_path / f"shard{k}")
        assert cli(*args, "--shard", f"{k}/3", "--out", shards[-1]).code == 0
    ids = [{s["index"] for s in Dataset(d).scenes()} for d in shards]
    assert ids == [{0, 3, 6}, {1, 4, 7}, {2, 5, 8}]
    r = cli("merge", tmp_path / "merged", *shards)
    assert r.code == 0, r.err
    assert digest(tmp_path / "merged") == digest(tmp_path / "single")
    merged = Dataset(tmp_path / "merged").manifest
    assert merged["shard"] is None and merged["complete"]
    assert validate_dataset(tmp_path / "merged") == []
    r = cli("merge", tmp_path / "m2", shards[0], shards[1])
    assert r.code == 2 and "shards 2/3 are missing" in r.err
    r = cli("merge", tmp_path / "m3", shards[0], shards[0], shards[1])
    assert r.code == 2 and "are both shard 0/3" in r.err
    r = cli(*args, "--shard", "1/3", "--out", shards[0])
    assert r.code == 2 and "holds shard 0/3" in r.err


def test_previews_inspect_and_validate(cli, full_size_dataset):
    previews = sorted((full_size_dataset / "previews").glob("*.png"))
    assert len(previews) == 8
    r = cli("inspect", full_size_dataset)
    assert r.code == 0
    assert "candidates per image" in r.out and "categories:" in r.out and "sources:" in r.out
    r = cli("inspect", full_size_dataset, "--json")
    summary = json.loads(r.out)
    scenes = Dataset(full_size_dataset).scenes()
    assert summary["objects"] == sum(len(s["objects"]) for s in scenes)
    assert summary["candidates_per_image"]["max"] == max(len(s["objects"]) for s in scenes)
    r = cli("validate", full_size_dataset)
    assert r.code == 0 and "follows the dataset contract" in r.out


def test_validate_cli_fails_with_a_precise_message(cli, tmp_path, small_dataset):
    import shutil
    bad = tmp_path / "bad"
    shutil.copytree(small_dataset, bad)
    lines = (bad / "scenes.jsonl").read_text().splitlines()
    rec = json.loads(lines[1])
    rec["objects"][0]["bbox"][2] = 999
    lines[1] = json.dumps(rec)
    (bad / "scenes.jsonl").write_text("\n".join(lines) + "\n")
    r = cli("validate", bad)
    assert r.code == 1
    assert "scenes.jsonl:2: field 'objects[0].bbox': x + w" in r.err


def test_a_scene_that_crashes_names_itself_and_keeps_the_rest(cli, tmp_path, monkeypatch):
    from scenegen import scene as scene_mod
    real = scene_mod.build_scene

    def flaky(sim, cfg, index):
        if index == 3:
            raise FloatingPointError("simulated physics blow-up")
        return real(sim, cfg, index)

    import scenegen.generate as gen
    monkeypatch.setattr(gen, "build_scene", flaky)
    out = tmp_path / "d"
    r = cli("--scenes", 6, "--out", out, "--workers", 1, *SMALL)
    assert r.code == 1
    assert "scene s000003 (index 3, seed" in r.err and "simulated physics blow-up" in r.err
    kept = [s["scene_id"] for s in Dataset(out).scenes()] if (out / "scenes.jsonl").exists() else []
    assert kept == ["s000000", "s000001", "s000002"]
    monkeypatch.setattr(gen, "build_scene", real)
    r = cli("--scenes", 6, "--out", out, "--workers", 1, *SMALL)
    assert r.code == 0 and "made 3" in r.out
    assert validate_dataset(out) == []


def test_resume_removes_what_a_killed_write_left(cli, tmp_path):
    # A SIGKILL during an atomic write leaves its temporary file; a kill's timing decides
    # whether one exists, so one is planted here where a killed run would leave it.
    out = tmp_path / "d"
    assert cli("--scenes", 2, "--out", out, "--workers", 1, *SMALL).code == 0
    stale = [out / "masks" / ".s000002.png.k1ll3d.tmp", out / "images" / ".s000002.png.x.tmp",
             out / ".scenes.jsonl.y.tmp"]
    for path in stale:
        path.write_bytes(b"half a file")
    assert cli("--scenes", 3, "--out", out, "--workers", 1, *SMALL).code == 0
    assert not list(out.rglob(".*.tmp"))
    assert validate_dataset(out) == []
