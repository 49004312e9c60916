"""`mtcm predict CHECKPOINT --image --boxes --text`: one free-text instruction on one image with
its candidate boxes, through the console script, the ranked candidates and source as JSON."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from scenegen.dataset import Dataset

MTCM = Path(sys.executable).with_name("mtcm")


@pytest.fixture(scope="module")
def run(tiny, tmp_path_factory):
    out = tmp_path_factory.mktemp("predict-one") / "run"
    from model.cli import main as mtcm
    assert mtcm(["train", str(tiny), "--out", str(out), "--epochs", "1", "--quiet"]) == 0
    return out / "last.pt"


def mtcm(*args, cwd):
    return subprocess.run([str(MTCM), *map(str, args)], cwd=cwd, capture_output=True, text=True)


def test_one_image_boxes_and_text_give_a_json_ranking(tiny, run, tmp_path):
    scene = Dataset(tiny).scenes()[0]
    objects = [{"bbox": o["bbox"], "object_id": o["object_id"]} for o in scene["objects"]]
    (tmp_path / "boxes.json").write_text(json.dumps(objects))
    r = mtcm("predict", run, "--image", tiny / scene["image"], "--boxes", "boxes.json",
             "--text", "the red one in the top left box, please", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    ids = [o["object_id"] for o in objects]
    assert sorted(x["object_id"] for x in out["ranking"]) == sorted(ids)
    scores = [x["score"] for x in out["ranking"]]
    assert scores == sorted(scores, reverse=True) and out["target"] == out["ranking"][0]["object_id"]
    assert out["source"] in {"tl", "tr", "bl", "br"}
    plain = [o["bbox"] for o in objects]  # bare [x, y, w, h] lists work too
    (tmp_path / "plain.json").write_text(json.dumps(plain))
    r = mtcm("predict", run, "--image", tiny / scene["image"], "--boxes", "plain.json",
             "--text", "a cup", cwd=tmp_path)
    assert r.returncode == 0 and len(json.loads(r.stdout)["ranking"]) == len(plain)


@pytest.mark.parametrize("extra, message", [
    ([], "needs --boxes"),
    (["--boxes", "missing.json", "--text", "x"], "cannot read the boxes"),
    (["--boxes", "bad.json", "--text", "x"], "box 0 is not [x, y, w, h]"),
])
def test_bad_robot_side_input_gets_one_line(tiny, run, tmp_path, extra, message):
    (tmp_path / "bad.json").write_text(json.dumps([[1, 2, 0, 5]]))
    image = tiny / Dataset(tiny).scenes()[0]["image"]
    r = mtcm("predict", run, "--image", image, *extra, cwd=tmp_path)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr


def test_a_dataset_prediction_still_needs_its_run_name(tiny, run, tmp_path):
    r = mtcm("predict", run, tiny, cwd=tmp_path)
    assert r.returncode == 2 and "--run NAME" in r.stderr


def test_the_text_precision_is_chosen_and_reported(tiny, run, tmp_path):
    from model.encoders import native_bfloat16
    scene = Dataset(tiny).scenes()[0]
    (tmp_path / "boxes.json").write_text(json.dumps([o["bbox"] for o in scene["objects"]]))
    args = ("predict", run, "--image", tiny / scene["image"], "--boxes", "boxes.json", "--text",
            "the small red thing in the bottom right box")
    outs = {}
    for extra in ([], ["--text-precision", "float32"], ["--text-precision", "bfloat16"]):
        r = mtcm(*args, *extra, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        outs[extra[-1] if extra else "auto"] = json.loads(r.stdout)
    assert outs["auto"]["text_precision"] == ("bfloat16" if native_bfloat16() else "float32")
    assert [outs[k]["text_precision"] for k in ("float32", "bfloat16")] == ["float32", "bfloat16"]
    f32, bf16 = ({x["index"]: x["score"] for x in outs[k]["ranking"]} for k in ("float32", "bfloat16"))
    assert f32.keys() == bf16.keys() and max(abs(f32[i] - bf16[i]) for i in f32) < 1e-2
    r = mtcm(*args, "--text-precision", "float16", cwd=tmp_path)
    assert r.returncode == 2 and "invalid choice: 'float16'" in r.stderr
    assert "Traceback" not in r.stderr
