"""The dataset as the app sees it, read only through scenegen's dataset module."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenegen.dataset import Dataset


@dataclass
class DatasetView:
    ds: Dataset
    scenes: dict[str, dict]
    objects: dict[tuple[str, str], dict]
    sources: dict[tuple[str, str], dict]
    instructions: dict[str, dict]
    by_target: dict[tuple[str, str], list[dict]]

    @classmethod
    def load(cls, root: str | Path) -> "DatasetView":
        ds = Dataset(root)
        ds.manifest  # fail early, with the file named, on a folder that is no dataset
        scenes = ds.scene_index()
        objects = {(sid, o["object_id"]): o for sid, s in scenes.items() for o in s["objects"]}
        sources = {(sid, x["source_id"]): x for sid, s in scenes.items() for x in s["sources"]}
        instructions = {r["instruction_id"]: r for r in ds.instructions()}
        by_target: dict[tuple[str, str], list[dict]] = {}
        for r in instructions.values():
            by_target.setdefault((r["scene_id"], r["target_id"]), []).append(r)
        return cls(ds, scenes, objects, sources, instructions, by_target)

    def image_path(self, scene_id: str) -> Path:
        return self.ds.image_path(self.scenes[scene_id])

    def target_rows(self, seed: int = 0) -> list[tuple]:
        """(scene_id, object_id, source_id, split, order_key) for every candidate object."""
        keys = sorted(self.objects)
        order = np.random.default_rng([seed, 0xA770]).permutation(len(keys))
        return [(sid, oid, self.objects[(sid, oid)]["source_id"], self.scenes[sid]["split"],
                 int(order[i])) for i, (sid, oid) in enumerate(keys)]

    def pick(self, scene_id: str, x: float, y: float) -> str | None:
        """The smallest candidate box that contains the click, or None for a miss."""
        best, best_area = None, None
        for o in self.scenes[scene_id]["objects"]:
            bx, by, bw, bh = o["bbox"]
            if bx <= x < bx + bw and by <= y < by + bh:
                if best_area is None or bw * bh < best_area:
                    best, best_area = o["object_id"], bw * bh
        return best
