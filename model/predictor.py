"""The inference API for robot integration.

    p = Predictor.from_checkpoint("runs/full/best.pt")
    out = p.predict(image, boxes, "bring me the red cup in the top left box")
    out["ranking"][0]  ->  {"index": 3, "object_id": "o3", "score": 0.91, "bbox": [...]}

``image`` is a PIL image or a path; ``boxes`` a list of [x, y, w, h] (or dicts with ``bbox`` and
optionally ``object_id`` / ``source_id``); ``sources`` (optional) a list of dicts with
``source_id`` and ``bbox``, by default the four quadrants tl/tr/bl/br of a boxes view.
Each scene (image, boxes, sources) is cached: its crops' features and the network's
language-free part (``MTCMAB.encode_candidates``), so that a second instruction about the same
scene only encodes the text and runs the language side of the network ("warm").  An image given
as a path is known by its path, inode, size and modification and change times, so a warm call
does not decode it; a PIL image by a hash of its pixels.
"""
from __future__ import annotations

import hashlib
import os
from collections import OrderedDict
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from .features import context_box, relation_vector, source_slot
from .train import encoder_kw, load_checkpoint

CACHED_SCENES = 64


class Predictor:
    """``candidate_cache=False`` runs the whole network on every call, as before the cache (the
    benchmark's baseline; same results).  ``threads``: torch's intra-op threads while the text
    and the network run, restored after (None: leave torch's setting).  One by default: beside
    a training job on two cores, two threads waited on each other (warm median 95-109 ms on two
    threads against 22-24 ms on one, measured before the candidate cache); feature extraction
    of a new scene keeps torch's setting.  ``text_precision``: the dtype the instruction's
    text encoder runs in; "auto" is bfloat16 where the CPU multiplies it natively (half the
    text forward, the same dev-set scores: docs/benchmarks.md, "Warm prediction") and float32,
    what the features were trained on, elsewhere."""

    def __init__(self, model, cfg, tcfg, text_path=None, backbone="efficientnet-lite0",
                 vision_weights=None, candidate_cache: bool = True, threads: int | None = 1,
                 text_precision: str = "auto"):
        from .encoders import TextEncoder, VisionEncoder, native_bfloat16
        self.model, self.cfg, self.tcfg = model, cfg, tcfg
        if text_precision == "auto":
            text_precision = "bfloat16" if native_bfloat16() else "float32"
        self.text = TextEncoder(text_path, precision=text_precision)
        self.vision = VisionEncoder(backbone, vision_weights)
        self.candidate_cache, self.threads = candidate_cache, threads
        self._scene_cache: OrderedDict[tuple, dict] = OrderedDict()

    @classmethod
    def from_checkpoint(cls, path: str | Path, **kw) -> "Predictor":
        model, cfg, tcfg, _ = load_checkpoint(path)
        kw = {**encoder_kw(tcfg), **kw}  # the run's encoders unless overridden
        return cls(model, cfg, tcfg, **kw)

    def _scene(self, w: int, h: int, boxes: list, sources: list | None,
               source_ids: list | None = None) -> dict:
        """``source_ids``: those a first call on these boxes found (the nearest-source search
        is most of this method's cost)."""
        if sources is None:
            sources = [{"source_id": s, "bbox": b} for s, b in
                       {"tl": [0, 0, w / 2, h / 2], "tr": [w / 2, 0, w / 2, h / 2],
                        "bl": [0, h / 2, w / 2, h / 2], "br": [w / 2, h / 2, w / 2, h / 2]}.items()]
        objects = []
        for i, b in enumerate(boxes):
            d = dict(b) if isinstance(b, dict) else {"bbox": list(b)}
            d.setdefault("object_id", f"o{i}")
            if "source_id" not in d and source_ids is not None:
                d["source_id"] = source_ids[i]
            elif "source_id" not in d:
                cx, cy = d["bbox"][0] + d["bbox"][2] / 2, d["bbox"][1] + d["bbox"][3] / 2
                nearest = min(sources, key=lambda s: _dist_to_box(cx, cy, s["bbox"]))
                d["source_id"] = nearest["source_id"]
            objects.append(d)
        return {"width": w, "height": h, "objects": objects, "sources": sources}

    def _visual(self, image, boxes: list, sources: list | None) -> tuple[dict, dict]:
        """The scene and its cached entry: features, and the network's language-free part."""
        if isinstance(image, (str, os.PathLike)):
            # Decoding a 640 x 480 PNG and hashing its pixels cost 2 ms of a warm call.  A file
            # rewritten or replaced gets a new mtime, ctime or inode, so a new key.
            st = os.stat(image)
            pixels = ("file", os.path.realpath(image), st.st_ino, st.st_size, st.st_mtime_ns,
                      st.st_ctime_ns)
        else:
            if not isinstance(image, Image.Image):
                image = Image.open(image)
            pixels = ("pixels", image.mode, image.size,
                      hashlib.sha256(image.tobytes()).hexdigest())
        key = (pixels, repr(boxes), repr(sources))
        entry = self._scene_cache.get(key)
        if entry is not None:
            self._scene_cache.move_to_end(key)
            return self._scene(entry["width"], entry["height"], boxes, sources,
                               entry["source_ids"]), entry
        if not isinstance(image, Image.Image):
            image = Image.open(image)
        image = image.convert("RGB")
        scene = self._scene(*image.size, boxes, sources)
        t_crops = [image.crop(_int_box(o["bbox"])) for o in scene["objects"]]
        c_crops = [image.crop(context_box(o["bbox"], self.tcfg.delta_c, scene["width"],
                                          scene["height"])) for o in scene["objects"]]
        entry = {"width": scene["width"], "height": scene["height"],
                 "source_ids": [o["source_id"] for o in scene["objects"]],
                 "f_t": torch.from_numpy(self.vision.target_features(t_crops).astype(np.float32)),
                 "f_c": torch.from_numpy(self.vision.context_features(c_crops).astype(np.float32)),
                 "x_r": torch.from_numpy(np.stack([relation_vector(scene, o)
                                                   for o in scene["objects"]])),
                 "owner": torch.zeros(len(scene["objects"]), dtype=torch.long)}
        if self.candidate_cache:
            with self._threaded():
                entry["candidates"] = self.model.encode_candidates(entry["f_t"], entry["f_c"],
                                                                   entry["x_r"])
        self._scene_cache[key] = entry
        while len(self._scene_cache) > CACHED_SCENES:
            self._scene_cache.popitem(last=False)
        return scene, entry

    @contextmanager
    def _threaded(self):
        before = torch.get_num_threads()
        if self.threads is None or self.threads == before:
            yield
            return
        torch.set_num_threads(self.threads)
        try:
            yield
        finally:
            torch.set_num_threads(before)

    @torch.inference_mode()
    def predict(self, image, boxes: list, instruction: str, sources: list | None = None) -> dict:
        if not boxes:
            raise ValueError("predict needs at least one candidate box")
        scene, vis = self._visual(image, boxes, sources)
        with self._threaded():
            tokens = torch.from_numpy(self.text.encode([instruction])[0].astype(np.float32))[None]
            out = self.model(tokens, torch.tensor([tokens.shape[1]]), vis["f_t"], vis["f_c"],
                             vis["x_r"], vis["owner"], candidates=vis.get("candidates"))
        scores = out["score"].numpy()
        order = np.argsort(-scores, kind="stable")
        top = int(order[0])
        slot = int(torch.argmax(out["source_logits"][top]))
        by_slot = {source_slot(scene, s["source_id"]): s["source_id"] for s in scene["sources"]}
        # A relation head's landmark query over the candidates (M,), summing to 1, and the
        # landmark relation's belief that each candidate fits the instruction's relation (M,).
        looks = ({"landmark": out["landmark_logp"].exp().numpy()}
                 if "landmark_logp" in out else {})
        fits = ({"relation": torch.sigmoid(out["relation_logit"]).numpy()}
                if "relation_logit" in out else {})
        # The kin comparison's membership (is it of the described kind?) and its belief that
        # each candidate holds the instruction's position and size among them (M,) each.
        if "compare_logit" in out:
            looks["kin"] = torch.sigmoid(out["kin_logit"]).numpy()
            fits["comparison"] = torch.sigmoid(out["compare_logit"]).numpy()
        return {**fits,
                "ranking": [{"index": int(i), "object_id": scene["objects"][i]["object_id"],
                             "score": float(scores[i]), "bbox": scene["objects"][i]["bbox"]}
                            for i in order],
                "target": scene["objects"][top]["object_id"],
                "source": by_slot.get(slot, scene["objects"][top]["source_id"]),
                "attention": {"context": out["a_c"][top].numpy().copy(),  # not the cache's
                              "context_box": context_box(scene["objects"][top]["bbox"],
                                                         self.tcfg.delta_c, scene["width"],
                                                         scene["height"]),
                              "language": out["a_l"][0].numpy(), **looks}}


def _int_box(b):
    x, y, w, h = b
    x1, y1 = max(int(x) + 1, int(np.ceil(x + w))), max(int(y) + 1, int(np.ceil(y + h)))
    return int(x), int(y), x1, y1


def _dist_to_box(x, y, b):
    bx, by, bw, bh = b
    dx = max(bx - x, 0, x - (bx + bw))
    dy = max(by - y, 0, y - (by + bh))
    return dx * dx + dy * dy
