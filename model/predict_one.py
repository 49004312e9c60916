"""`mtcm predict CHECKPOINT --image IMG --boxes BOXES.json --text "..."`: the robot-side path.
One free-text instruction on one image with its candidate boxes, through ``Predictor``; prints
the ranked candidates and the source as JSON on stdout.

BOXES.json is a list of candidates, each [x, y, w, h] in pixels of the image (COCO, origin top
left) or an object {"bbox": [...], "object_id": "...", "source_id": "..."}; or an object
{"objects": [...], "sources": [{"source_id": "tl", "bbox": [...]}, ...]} that also names the
sources (by default the four quadrants tl/tr/bl/br of a boxes view)."""
from __future__ import annotations

import json
from pathlib import Path

from .config import TEXT_PRECISIONS


def add_options(p) -> None:
    p.add_argument("--image", metavar="IMG",
                   help="one image to predict on, instead of DATASET (default: none)")
    p.add_argument("--boxes", metavar="FILE.json",
                   help="the image's candidate boxes, with --image (default: none)")
    p.add_argument("--text", help="the instruction, with --image (default: none)")
    p.add_argument("--text-precision", choices=("auto", *TEXT_PRECISIONS), default="auto",
                   help="the dtype the text encoder runs in, with --image; auto: bfloat16 where "
                   "the CPU has it natively, else float32 (default: auto)")


def _boxes(path: str) -> tuple[list, list | None]:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: cannot read the boxes ({e})") from None
    objects, sources = (data.get("objects"), data.get("sources")) if isinstance(data, dict) \
        else (data, None)
    if not isinstance(objects, list) or not objects:
        raise ValueError(f"{path}: expected a non-empty list of boxes, or an object with 'objects'")
    for k, b in enumerate(objects):
        box = b.get("bbox") if isinstance(b, dict) else b
        if not (isinstance(box, list) and len(box) == 4
                and all(isinstance(v, (int, float)) for v in box) and box[2] > 0 and box[3] > 0):
            raise ValueError(f"{path}: box {k} is not [x, y, w, h] with a positive width and height")
    return objects, sources


def predict_one(args) -> dict:
    """The Predictor's answer, made JSON-ready (arrays as lists, ranking first)."""
    from PIL import Image, UnidentifiedImageError

    from .predictor import Predictor
    if not (args.boxes and args.text):
        raise ValueError("--image needs --boxes FILE.json and --text \"...\"")
    objects, sources = _boxes(args.boxes)
    try:
        image = Image.open(args.image)
        image.load()
    except (OSError, UnidentifiedImageError) as e:
        raise ValueError(f"{args.image}: cannot read the image ({e})") from None
    predictor = Predictor.from_checkpoint(args.checkpoint, text_precision=args.text_precision)
    out = predictor.predict(image, objects, args.text, sources)
    return {"instruction": args.text, "target": out["target"], "source": out["source"],
            "text_precision": predictor.text.precision,
            "ranking": [{**r, "bbox": [float(v) for v in r["bbox"]]} for r in out["ranking"]]}
