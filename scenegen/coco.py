"""COCO instances export: one image per scene, one annotation per candidate object."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from . import catalogue
from .dataset import Dataset, DatasetError, write_json_atomic


def coco_instances(ds: Dataset, split: str | None = None, masks: bool = True) -> dict:
    """COCO dict; ids start at 1 (category 0 is reserved by many detectors as background).

    With ``masks`` (and pycocotools installed) each annotation carries the object's visible
    region as compressed RLE, decoded from the scene's mask image.
    """
    rle_encode = None
    if masks:
        try:
            from pycocotools import mask as mask_utils
            rle_encode = mask_utils.encode
        except ImportError:
            rle_encode = None
    # The manifest's ids: a later world's catalogue has categories v1's table lacks.
    ids = ds.manifest.get("vocabularies", {}).get("category_ids") or catalogue.CATEGORY_IDS
    images, annotations = [], []
    for scene in ds.scenes():
        if split and scene["split"] != split:
            continue
        image_id = scene["index"] + 1
        images.append({"id": image_id, "file_name": scene["image"], "width": scene["width"],
                       "height": scene["height"], "scene_id": scene["scene_id"],
                       "split": scene["split"], "layout": scene["layout"]})
        label = None
        if rle_encode and "mask" in scene:
            with Image.open(ds.root / scene["mask"]) as im:
                label = np.asarray(im)
        for obj in scene["objects"]:
            x, y, w, h = obj["bbox"]
            ann = {"id": len(annotations) + 1, "image_id": image_id,
                   "category_id": ids[obj["category"]],
                   "bbox": [x, y, w, h], "area": obj.get("pixels", w * h), "iscrowd": 0,
                   "object_id": obj["object_id"], "color": obj["color"], "size": obj["size"],
                   "source_id": obj["source_id"], "visible_fraction": obj["visible_fraction"]}
            if label is not None:
                rle = rle_encode(np.asfortranarray(label == int(obj["object_id"][1:]) + 1))
                ann["segmentation"] = {"size": rle["size"], "counts": rle["counts"].decode()}
            annotations.append(ann)
    if not images:
        raise DatasetError(ds.root, f"no scenes in split {split!r}" if split else "no scenes")
    categories = [{"id": cid, "name": name, "supercategory": "daily_object"}
                  for name, cid in ids.items()]
    return {"info": {"description": f"fetchlab dataset {ds.manifest['name']}",
                     "version": str(ds.manifest["format_version"])},
            "licenses": [], "images": images, "annotations": annotations,
            "categories": categories}


def export_coco(root: str | Path, out: str | Path | None = None, split: str | None = None) -> Path:
    ds = Dataset(root)
    data = coco_instances(ds, split)
    path = Path(out) if out else ds.root / f"coco_{split or 'all'}.json"
    write_json_atomic(path, data)
    return path
