"""mtcm adapt-vision: fine-tuning EfficientNet-Lite0 on a dataset's object labels, then training
on the adapted encoder's features (real backbone, real crops of the tiny scenes)."""
from __future__ import annotations

import json

import pytest
import torch

from model.adapt import Adapter
from model.cli import main as mtcm
from model.encoders import VisionEncoder
from model.features import FeatureStore
from model.train import load_checkpoint


@pytest.fixture(scope="module")
def adapted(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("adapt") / "new" / "lite0.pth"  # a folder to make
    assert mtcm(["adapt-vision", str(tiny), "--out", str(out), "--epochs", "3", "--quiet"]) == 0
    return out


def test_only_the_blocks_after_the_context_block_change(adapted):
    base, new = VisionEncoder(), VisionEncoder("efficientnet-lite0", str(adapted))
    cut = Adapter(base).cut
    old_sd, new_sd = base.net.state_dict(), new.net.state_dict()
    assert old_sd.keys() == new_sd.keys()
    changed = {k for k in old_sd if not torch.equal(old_sd[k], new_sd[k])}
    frozen = {k for k in old_sd if k.startswith(("_conv_stem", "_bn0"))
              or any(k.startswith(f"_blocks.{i}.") for i in range(cut))}
    assert changed and not changed & frozen  # the context map is what it was
    assert any(k.startswith("_conv_head") for k in changed)


def test_from_block_adapts_the_context_map_too(tiny, adapted, tmp_path, mtcm_cli):
    """--from-block 9: blocks 9 and 10 (the context block) change, block 8 does not, and the
    context features follow the new map, while the default cut leaves them as ImageNet's."""
    out = tmp_path / "low.pth"
    r = mtcm_cli("adapt-vision", str(tiny), "--out", str(out), "--epochs", "1",
                 "--from-block", "9", "--quiet")
    assert r.code == 0, r.err
    base = VisionEncoder().net.state_dict()
    low = torch.load(out, weights_only=True)
    changed = {k for k in base if not torch.equal(base[k], low[k])}
    assert any(k.startswith("_blocks.9.") for k in changed)
    assert any(k.startswith("_blocks.10.") for k in changed)
    assert not any(k.startswith(("_blocks.8.", "_conv_stem", "_bn0")) for k in changed)
    assert json.loads(out.with_name(out.name + ".json").read_text())["config"]["from_block"] == 9
    crops = [crop for _, crop in FeatureStore(tiny, progress=False)._crops(None)][:4]
    maps = {name: VisionEncoder("efficientnet-lite0", w).context_features(crops)
            for name, w in (("imagenet", None), ("default", str(adapted)), ("low", str(out)))}
    assert torch.equal(torch.as_tensor(maps["imagenet"]), torch.as_tensor(maps["default"]))
    assert not torch.allclose(torch.as_tensor(maps["imagenet"]).float(),
                              torch.as_tensor(maps["low"]).float())


def test_report_names_what_it_learned(adapted):
    report = json.loads(adapted.with_name(adapted.name + ".json").read_text())
    losses = [row["loss"] for row in report["history"]]
    assert len(losses) == 3 and losses[-1] < losses[0]  # it learns the train crops
    assert report["config"]["seed"] == 0 and report["objects"]["train"] > 20
    assert set(report["vocab"]) == {"category", "color"}
    # A number, or null where no val object has a value the train split has (JSON has no NaN).
    val = [report["history"][-1][f"val_{a}"] for a in ("category", "color")]
    assert all(v is None or 0.0 <= v <= 1.0 for v in val) and any(v is not None for v in val)


def test_same_seed_same_weights_other_seed_other_weights(tiny, adapted, tmp_path, mtcm_cli):
    for name, seed in (("again.pth", "0"), ("other.pth", "1")):
        assert mtcm_cli("adapt-vision", str(tiny), "--out", str(tmp_path / name), "--epochs", "3",
                   "--seed", seed, "--quiet").code == 0
    ref = torch.load(adapted, weights_only=True)
    again = torch.load(tmp_path / "again.pth", weights_only=True)
    other = torch.load(tmp_path / "other.pth", weights_only=True)
    assert all(torch.equal(ref[k], again[k]) for k in ref)
    assert not all(torch.equal(ref[k], other[k]) for k in ref)


def test_features_are_keyed_by_the_weights_content(tiny, adapted, tmp_path):
    """Two adapted files of one name and size must not share a feature cache."""
    twin = tmp_path / adapted.name
    sd = torch.load(adapted, weights_only=True)
    sd["_conv_head.weight"] = sd["_conv_head.weight"] + 1.0
    torch.save(sd, twin.with_name(twin.name + ".tmp"))  # as adapt_vision writes it
    twin.with_name(twin.name + ".tmp").replace(twin)
    assert twin.stat().st_size == adapted.stat().st_size
    low = tmp_path / "low.pth"  # as if adapted from block 10: the context map changes
    sd["_blocks.10._bn2.running_mean"] = sd["_blocks.10._bn2.running_mean"] + 1.0
    torch.save(sd, low)
    keys = [FeatureStore(tiny, vision_weights=w, progress=False).keys()
            for w in (None, str(adapted), str(twin), str(low))]
    assert len({k["target"] for k in keys}) == 4
    assert len({k["text"] for k in keys}) == 1  # the instructions' features stay shared
    # The default cut leaves the stem and blocks 0-10 as they were: ImageNet's context cache
    # serves, and only a change below the cut invalidates it.
    assert keys[0]["context"] == keys[1]["context"] == keys[2]["context"] != keys[3]["context"]


def test_train_on_adapted_features_and_predict(tiny, adapted, tmp_path, mtcm_cli):
    run = tmp_path / "run"
    r = mtcm_cli("train", str(tiny), "--out", str(run), "--epochs", "1", "--vision-weights",
            str(adapted), "--quiet")
    assert r.code == 0, r.err
    _, _, tcfg, _ = load_checkpoint(run / "best.pt")
    assert tcfg.vision_weights == str(adapted)  # eval, predict and Predictor load it again
    store = FeatureStore(tiny, vision_weights=str(adapted), progress=False)
    feats = store.load()
    enc = VisionEncoder("efficientnet-lite0", str(adapted))
    (key, crop), = [next(store._crops(None))]
    assert torch.allclose(torch.from_numpy(enc.target_features([crop])[0].astype("float32")),
                          torch.from_numpy(feats["target"][key].astype("float32")), atol=1e-2)
    assert mtcm_cli("eval", str(run / "best.pt"), str(tiny), "--quiet").code == 0
    from model.predictor import Predictor
    robot = Predictor.from_checkpoint(run / "best.pt")
    assert robot.vision.weights == str(adapted)
    assert torch.equal(robot.vision.net.state_dict()["_conv_head.weight"],
                       enc.net.state_dict()["_conv_head.weight"])


def test_bad_input_is_named(tiny, tmp_path, mtcm_cli):
    r = mtcm_cli("adapt-vision", str(tiny), "--out", str(tmp_path / "w.pth"), "--epochs", "0")
    assert r.code == 2 and "--epochs must be at least 1" in r.err
    r = mtcm_cli("adapt-vision", str(tiny), "--out", str(tmp_path / "w.pth"), "--lr", "-1")
    assert r.code == 2 and "--lr must be positive" in r.err
    r = mtcm_cli("adapt-vision", str(tiny), "--out", str(tmp_path / "w.pth"), "--from-block", "16")
    assert r.code == 2 and "1..15" in r.err and "got 16" in r.err
    assert not (tmp_path / "w.pth").exists()
    r = mtcm_cli("adapt-vision", str(tmp_path / "nope"), "--out", str(tmp_path / "w.pth"))
    assert r.code == 2 and "does not exist" in r.err
    r = mtcm_cli("train", str(tiny), "--out", str(tmp_path / "r"), "--vision-weights",
            str(tmp_path / "missing.pth"), "--quiet")
    assert r.code == 2 and "missing.pth" in r.err
    for bad, why in ((b"half a file", "not a PyTorch state dict"), (None, "of tensors")):
        corrupt = tmp_path / "corrupt.pth"  # truncated, or a pickle of something else
        if bad:
            corrupt.write_bytes(bad)
        else:
            torch.save({"epoch": 3}, corrupt)
        r = mtcm_cli("train", str(tiny), "--out", str(tmp_path / "r"), "--vision-weights",
                     str(corrupt), "--quiet")
        assert r.code == 2 and str(corrupt) in r.err and why in r.err, r.err
        assert not (tmp_path / "r" / "last.pt").exists()
    assert not (tmp_path / "w.pth").exists()
