"""COCO export round-trips through pycocotools."""
from __future__ import annotations

import json

import numpy as np
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO

from scenegen.dataset import Dataset


def test_export_loads_in_pycocotools(cli, full_size_dataset, tmp_path):
    out = tmp_path / "coco.json"
    r = cli("export-coco", full_size_dataset, "--out", out)
    assert r.code == 0, r.err
    coco = COCO(str(out))
    scenes = Dataset(full_size_dataset).scenes()
    assert len(coco.getImgIds()) == len(scenes)
    assert len(coco.getAnnIds()) == sum(len(s["objects"]) for s in scenes)
    # the ids of the dataset's own world (v2's catalogue has more categories than v1's 19)
    ids = Dataset(full_size_dataset).manifest["vocabularies"]["category_ids"]
    assert min(coco.getCatIds()) >= 1 and len(coco.getCatIds()) == len(ids)
    assert {c["name"]: c["id"] for c in coco.loadCats(coco.getCatIds())} == ids
    by_file = {s["image"]: s for s in scenes}
    for img in coco.loadImgs(coco.getImgIds()):
        scene = by_file[img["file_name"]]
        anns = coco.loadAnns(coco.getAnnIds(imgIds=img["id"]))
        objects = {o["object_id"]: o for o in scene["objects"]}
        assert {a["object_id"] for a in anns} == set(objects)
        for a in anns:
            obj = objects[a["object_id"]]
            assert a["bbox"] == obj["bbox"]
            assert coco.loadCats(a["category_id"])[0]["name"] == obj["category"]
            m = coco.annToMask(a)  # the RLE decodes to the object's visible pixels
            assert m.sum() == obj["pixels"] == a["area"]
            assert list(mask_utils.toBbox(a["segmentation"])) == obj["bbox"]


def test_export_one_split(cli, small_dataset, tmp_path):
    out = tmp_path / "val.json"
    assert cli("export-coco", small_dataset, "--split", "val", "--out", out).code == 0
    data = json.loads(out.read_text())
    assert data["images"] and all(i["split"] == "val" for i in data["images"])
    assert len({a["id"] for a in data["annotations"]}) == len(data["annotations"])
    assert np.all(np.array([a["id"] for a in data["annotations"]]) >= 1)
