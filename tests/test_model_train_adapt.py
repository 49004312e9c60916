"""`mtcm train` adapts the vision encoder first by default (TrainConfig.adapt_vision): the
adapted weights live in the run folder, the checkpoint points to them, and every path that
loads the run (eval, predict, Predictor) uses them, from another folder or after a move."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from model.encoders import VisionEncoder
from model.train import ADAPTED, load_checkpoint

MTCM = Path(sys.executable).with_name("mtcm")


@pytest.fixture(scope="module")
def run(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("train-adapt") / "run"
    from model.cli import main as mtcm
    assert mtcm(["train", str(tiny), "--out", str(out), "--epochs", "1", "--seed", "3",
                 "--quiet"]) == 0
    return out


def test_the_default_run_adapts_into_its_folder_and_trains_on_it(run, tiny):
    weights = run / ADAPTED
    report = json.loads(weights.with_name(ADAPTED + ".json").read_text())
    assert report["config"]["seed"] == 3 and report["datasets"] == [str(tiny)]
    assert report["objects"]["train"] > 0
    _, _, tcfg, _ = load_checkpoint(run / "best.pt")
    assert tcfg.adapt_vision and Path(tcfg.vision_weights) == weights.resolve()
    adapted, imagenet = VisionEncoder("efficientnet-lite0", str(weights)), VisionEncoder()
    assert not torch.equal(adapted.net.state_dict()["_conv_head.weight"],
                           imagenet.net.state_dict()["_conv_head.weight"])
    from model.predictor import Predictor
    assert Predictor.from_checkpoint(run / "best.pt").vision.weights == str(weights.resolve())


def test_a_moved_run_still_finds_its_encoder(run, tiny, tmp_path):
    moved = tmp_path / "elsewhere" / "run"
    shutil.copytree(run, moved)
    (moved / "last.pt").unlink()
    # The checkpoint's absolute path is gone once the original is; the copy's own file is used.
    hidden = run / ADAPTED
    hidden.rename(run / "hidden.pth")
    try:
        _, _, tcfg, _ = load_checkpoint(moved / "best.pt")
        assert tcfg.vision_weights == str(moved / ADAPTED)
        r = subprocess.run([str(MTCM), "eval", "elsewhere/run/best.pt", str(tiny), "--split",
                            "all", "--json"], cwd=tmp_path, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["n"] > 0
    finally:
        (run / "hidden.pth").rename(hidden)


def test_a_resumed_run_keeps_its_adapted_encoder(run, tiny, mtcm_cli):
    weights = run / ADAPTED
    before = weights.stat().st_mtime_ns, weights.read_bytes()
    r = mtcm_cli("train", tiny, "--out", run, "--epochs", "2", "--seed", "3", "--resume",
                 "--quiet")
    assert r.code == 0, r.err
    assert (weights.stat().st_mtime_ns, weights.read_bytes()) == before


def test_no_adapt_vision_trains_on_imagenet(tiny, tmp_path, mtcm_cli):
    r = mtcm_cli("train", tiny, "--out", tmp_path / "r", "--epochs", "1", "--no-adapt-vision",
                 "--quiet")
    assert r.code == 0, r.err
    _, _, tcfg, _ = load_checkpoint(tmp_path / "r" / "best.pt")
    assert not tcfg.adapt_vision and tcfg.vision_weights is None
    assert not (tmp_path / "r" / ADAPTED).exists()


def test_unlabelled_scenes_keep_imagenet_and_say_so(tiny, tmp_path, mtcm_cli):
    bare = tmp_path / "bare"
    shutil.copytree(tiny, bare, ignore=shutil.ignore_patterns("cache", "features*"))
    rows = [json.loads(line) for line in (bare / "scenes.jsonl").read_text().splitlines()]
    for scene in rows:  # as `mtcm import-pfnpic` writes them: PFN-PIC names neither
        for o in scene["objects"]:
            o["category"] = o["color"] = "unknown"
    (bare / "scenes.jsonl").write_text("".join(json.dumps(s) + "\n" for s in rows))
    r = mtcm_cli("train", bare, "--out", tmp_path / "r", "--epochs", "1", "--quiet")
    assert r.code == 0, r.err
    assert "vision encoder stays ImageNet's" in r.err
    _, _, tcfg, _ = load_checkpoint(tmp_path / "r" / "best.pt")
    assert tcfg.vision_weights is None and not (tmp_path / "r" / ADAPTED).exists()


def test_adapting_another_backbone_is_refused_in_one_line(tiny, tmp_path, mtcm_cli):
    r = mtcm_cli("train", tiny, "--out", tmp_path / "r", "--backbone", "resnet50",
                 "--vision-weights", tmp_path / "w.pth", "--adapt-vision", "--quiet")
    assert r.code == 2 and "needs --backbone efficientnet-lite0" in r.err
    assert "Traceback" not in r.err and len(r.err.strip().splitlines()) == 1
