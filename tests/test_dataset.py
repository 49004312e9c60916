"""The contract module: reading, atomic writing, and one test per kind of corruption."""
from __future__ import annotations

import json
import shutil

import pytest
from hypothesis import given, settings, strategies as st

from scenegen import dataset
from scenegen.dataset import Dataset, DatasetError, JsonlAppender, validate_dataset


@pytest.fixture
def copy(small_dataset, tmp_path):
    dst = tmp_path / "ds"
    shutil.copytree(small_dataset, dst)
    return dst


def _lines(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


def _rewrite(path, records):
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def test_generated_dataset_is_valid(small_dataset):
    assert validate_dataset(small_dataset) == []
    ds = Dataset(small_dataset)
    assert len(ds.scenes()) == ds.manifest["counts"]["scenes"] == 16


@pytest.mark.parametrize("mutate, expect", [
    (lambda r: r.pop("split"), "scenes.jsonl:3: field 'split': is missing"),
    (lambda r: r.update(split="dev"), "field 'split': must be one of train, val, test"),
    (lambda r: r["objects"][0].update(bbox=[1, 2, 3]), "field 'objects[0].bbox': expected [x, y, w, h]"),
    (lambda r: r["objects"][0].update(bbox=[190, 2, 30, 5]), "x + w = 220 exceeds image width 200"),
    (lambda r: r["objects"][0].update(bbox=[1, 2, 0, 5]), "width and height must be positive"),
    (lambda r: r["objects"][0].update(source_id="zz"), "'zz' is not one of this scene's sources"),
    (lambda r: r["objects"][0].update(visible_fraction=1.5), "must lie in [0, 1]"),
    (lambda r: r["objects"].append(dict(r["objects"][0])), "duplicate object id"),
    (lambda r: r.update(width="200"), "field 'width': expected an integer, got str"),
    (lambda r: r["camera"].update(view=[0.0] * 15), "field 'camera.view': expected a list of 16"),
    (lambda r: r.update(image="images/other.png"), "field 'image': must be 'images/"),
    (lambda r: r.update(seed=True), "field 'seed': expected an integer, got a boolean"),
])
def test_validator_names_file_line_and_field(copy, mutate, expect):
    path = copy / "scenes.jsonl"
    records = _lines(path)
    mutate(records[2])
    _rewrite(path, records)
    errors = validate_dataset(copy)
    assert errors and expect in errors[0], errors


def test_bad_json_line(copy):
    path = copy / "scenes.jsonl"
    lines = path.read_text().splitlines()
    lines[4] = lines[4][:-10]
    path.write_text("\n".join(lines) + "\n")
    [err] = validate_dataset(copy)
    assert err.startswith("scenes.jsonl:5: not valid JSON")


def test_torn_last_line_is_reported_then_repaired(copy):
    path = copy / "scenes.jsonl"
    with open(path, "ab") as f:
        f.write(b'{"scene_id": "s0000')
    [err] = validate_dataset(copy)
    assert "last line is incomplete" in err and ":17:" in err
    assert dataset.repair_torn_tail(path)
    assert validate_dataset(copy) == []


def test_duplicate_scene_and_count_mismatch(copy):
    path = copy / "scenes.jsonl"
    records = _lines(path)
    _rewrite(path, records + [records[0]])
    errors = validate_dataset(copy)
    assert any("duplicate scene id 's000000' (first on line 1)" in e for e in errors)
    assert any("says 16 scenes, scenes.jsonl has 17" in e for e in errors)


def test_missing_and_wrong_size_image(copy):
    (copy / "images" / "s000001.png").unlink()
    shutil.copy(copy / "masks" / "s000002.png", copy / "images" / "s000002.png")
    (copy / "images" / "s000003.png").write_bytes(b"not a png")
    (copy / "masks" / "s000004.png").unlink()
    from PIL import Image
    Image.new("L", (10, 10)).save(copy / "masks" / "s000005.png")
    errors = "\n".join(validate_dataset(copy))
    assert "scenes.jsonl:5: field 'mask': mask masks/s000004.png is missing" in errors
    assert "field 'mask': masks/s000005.png is 10x10, the record says 200x150" in errors
    assert "field 'image': image images/s000001.png is missing" in errors
    assert "s000003.png: not a PNG image" in errors
    # Same size, so the mask copy passes the size check: the check reads real headers.
    assert "s000002" not in errors


def test_wrong_split_sizes_in_manifest(copy):
    m = json.loads((copy / "dataset.json").read_text())
    m["splits"]["train"] += 1
    (copy / "dataset.json").write_text(json.dumps(m))
    assert any("field 'splits.train'" in e for e in validate_dataset(copy))


def test_manifest_errors(copy):
    (copy / "dataset.json").write_text("{broken")
    assert "dataset.json: not valid JSON" in validate_dataset(copy)[0]
    (copy / "dataset.json").write_text(json.dumps({"format_version": 2}))
    assert "this fetchlab reads format 1, got 2" in validate_dataset(copy)[0]
    (copy / "dataset.json").unlink()
    assert "no manifest" in validate_dataset(copy)[0]


def test_references_between_files(copy):
    ds = Dataset(copy)
    scene = ds.scenes()[0]
    ok = {"instruction_id": "i1", "scene_id": scene["scene_id"],
          "target_id": scene["objects"][0]["object_id"], "source_id": scene["objects"][0]["source_id"],
          "text": "grab it", "origin": "template", "annotator": "t", "tags": [],
          "created_at": "2026-12-12T10:00:00Z", "split": scene["split"]}
    bad = dict(ok, instruction_id="i2", target_id="o999")
    _rewrite(copy / "instructions.jsonl", [ok, bad])
    trial = {"trial_id": "t1", "session_id": "x", "participant": "p1", "instruction_id": "i9",
             "scene_id": scene["scene_id"], "chosen_target_id": "o1", "correct": False,
             "rt_ms": 100.0, "practice": False, "created_at": "2026-12-12T10:00:00Z"}
    _rewrite(copy / "trials.jsonl", [trial])
    pred = {"instruction_id": "i1", "scene_id": "nope", "run": "r", "predicted_target_id": "o1",
            "predicted_source_id": "tl", "scores": {"o1": 0.5}}
    (copy / "predictions").mkdir()
    _rewrite(copy / "predictions" / "r.jsonl", [pred])
    errors = "\n".join(validate_dataset(copy))
    assert "instructions.jsonl:2: field 'target_id': 'o999' is not a candidate" in errors
    assert "trials.jsonl:1: field 'instruction_id': unknown instruction 'i9'" in errors
    assert "predictions/r.jsonl:1: field 'scene_id': unknown scene 'nope'" in errors


def test_record_validators_for_every_kind():
    with pytest.raises(DatasetError, match="field 'rt_ms': must not be negative"):
        dataset.validate_trial({"trial_id": "t", "session_id": "s", "participant": "p",
                                "instruction_id": "i", "scene_id": "s", "chosen_target_id": None,
                                "correct": True, "rt_ms": -1, "practice": False,
                                "created_at": "2026-01-01T00:00:00Z"})
    with pytest.raises(DatasetError, match="field 'text': is empty"):
        dataset.validate_instruction({"instruction_id": "i", "scene_id": "s", "target_id": "o",
                                      "source_id": "tl", "text": "  ", "origin": "human",
                                      "annotator": "a", "tags": [], "split": "train",
                                      "created_at": "2026-01-01T00:00:00Z"})
    with pytest.raises(DatasetError, match="field 'scores.o1': expected a number"):
        dataset.validate_prediction({"instruction_id": "i", "scene_id": "s", "run": "r",
                                     "predicted_target_id": "o1", "predicted_source_id": "tl",
                                     "scores": {"o1": "high"}})


def test_atomic_write_leaves_old_file_on_invalid_records(tmp_path):
    path = tmp_path / "x.jsonl"
    path.write_text("old\n")
    with pytest.raises(DatasetError):
        dataset.write_jsonl_atomic(path, [{"scene_id": "s1"}], "scene")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["x.jsonl"]  # no temp file left


def test_appender_validates_and_repairs(tmp_path, small_dataset):
    rec = Dataset(small_dataset).scenes()[0]
    path = tmp_path / "scenes.jsonl"
    path.write_bytes(dataset.dumps_line(rec).encode() + b'{"torn')
    with JsonlAppender(path, "scene") as app:
        app.append(rec)
        with pytest.raises(DatasetError, match="field 'scene_id': is missing"):
            app.append({"seed": 1})
    assert dataset.read_jsonl(path, "scene") == [rec, rec]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 29), st.integers(0, 39)), min_size=0, max_size=50))
def test_bbox_from_mask_is_tight(pixels):
    import numpy as np
    from scenegen.labels import bbox_from_mask
    mask = np.zeros((30, 40), dtype=bool)
    for r, c in pixels:
        mask[r, c] = True
    bbox, count = bbox_from_mask(mask)
    assert count == mask.sum()
    if not pixels:
        assert bbox is None
        return
    rows, cols = zip(*pixels)
    assert bbox == [min(cols), min(rows), max(cols) - min(cols) + 1, max(rows) - min(rows) + 1]
