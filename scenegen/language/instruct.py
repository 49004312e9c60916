"""K templated instructions per target for every scene of a dataset.

Deterministic: target j of scene i draws from SeedSequence([dataset seed, instruct seed, i, j]).
Each instruction is checked by the resolver: ``unique`` is true only when its frame fits the
target alone.  Human-written and imported instructions already in ``instructions.jsonl`` are
kept; only ``origin: "template"`` records are replaced.

Two phrasings share the frames: ``v1`` (the original short templates, ``realise.py``) and ``v2``
(longer, people-like, ``realise_v2.py``).  v1 output is kept byte-identical to what it has
always been, so datasets made before v2 existed can be regenerated exactly.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..dataset import Dataset
from .frames import resolve
from .graph import SceneGraph
from .realise import realise
from .realise_v2 import realise_v2
from .refexp import describe, people_overspecify

ANNOTATOR = "template-v1"
ANNOTATORS = {"v1": ANNOTATOR, "v2": "template-v2"}
PHRASINGS = tuple(ANNOTATORS)


@dataclass(frozen=True)
class InstructConfig:
    per_target: int = 3  # PFN-PIC has about 3 instructions a target
    seed: int = 0
    ambiguous_rate: float = 0.1  # share deliberately under-specified
    over_rate: float = 0.5  # share over-specified (people add colour and source unasked)
    destination_rate: float = 0.4  # share with "... and put it in the bottom right box"
    negation_rate: float = 0.35  # chance a usable colour contrast is said as "not <colour>"
    typo_rate: float = 0.05
    casual_rate: float = 0.1
    phrasing: str = "v2"  # people-like (realise_v2.py); "v1" the original short templates.
    # Trained on 600 mixed scenes (+ the free-form train part), 4 epochs, seed 0: people's dev
    # instructions 78.8 % top-1 with v2 against 70.1 % with v1 (benchmarks/results/freeform-v2.md)

    def __post_init__(self):
        if self.phrasing not in PHRASINGS:
            raise ValueError(f"phrasing must be one of {', '.join(PHRASINGS)}, got {self.phrasing!r}")
        if not isinstance(self.per_target, int) or not 1 <= self.per_target <= 20:
            raise ValueError(f"per_target must be an integer from 1 to 20, got {self.per_target!r}")
        for name in ("ambiguous_rate", "over_rate", "destination_rate", "negation_rate",
                     "typo_rate", "casual_rate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {v}")
        if self.ambiguous_rate + self.over_rate > 1.0:
            raise ValueError("ambiguous_rate + over_rate must not exceed 1")


def instructions_for_scene(scene: dict, cfg: InstructConfig, base_seed: int,
                           created_at: str) -> list[dict]:
    graph = SceneGraph(scene)
    out = []
    for j, obj in enumerate(scene["objects"]):
        target = obj["object_id"]
        rng = np.random.default_rng([base_seed, cfg.seed, scene.get("index", 0), j, 0x1257])
        texts: set[str] = set()
        for k in range(cfg.per_target):
            for _attempt in range(6):  # a few redraws to keep a target's instructions distinct
                rec = _one(graph, scene, obj, rng, cfg)
                if rec["text"] not in texts:
                    break
            texts.add(rec["text"])
            rec.update(instruction_id=f"i-{scene['scene_id']}-{target}-{k}",
                       created_at=created_at, seed=cfg.seed)
            out.append(rec)
    return out


def _one(graph: SceneGraph, scene: dict, obj: dict, rng, cfg: InstructConfig) -> dict:
    target = obj["object_id"]
    u = rng.uniform()
    style = "ambiguous" if u < cfg.ambiguous_rate else (
        "over" if u < cfg.ambiguous_rate + cfg.over_rate else "minimal")
    frame = describe(graph, target, rng, style, cfg.negation_rate)
    if cfg.phrasing == "v2":
        said = people_overspecify(graph, frame, target, rng, style)
        if said != frame and style == "minimal":
            style = "over"
        frame = said
    others = [s["source_id"] for s in scene["sources"] if s["source_id"] != obj["source_id"]]
    if others and rng.uniform() < cfg.destination_rate:
        frame = frame.with_(destination=others[int(rng.integers(len(others)))])
    fits = resolve(frame, graph)
    assert target in fits, "generator bug: a frame must be true of its target"
    unique = fits == {target}
    mentions = None
    if cfg.phrasing == "v2":
        text, tags, template, mentions = realise_v2(frame, scene, graph, fits, target, rng,
                                                    cfg.typo_rate, cfg.casual_rate)
    else:
        text, tags, template = realise(frame, scene, rng, cfg.typo_rate, cfg.casual_rate)
    if not unique:
        tags.add("ambiguous")
    rec = {"scene_id": scene["scene_id"], "target_id": target, "source_id": obj["source_id"],
           "text": text, "origin": "template", "annotator": ANNOTATORS[cfg.phrasing],
           "tags": sorted(tags), "split": scene["split"], "unique": unique, "style": style,
           "frame": frame.to_dict(), "matches": sorted(fits), "template": template}
    if mentions is not None:
        rec["mentions"] = mentions
    return rec


def instruct_dataset(root: str | Path, cfg: InstructConfig, progress: bool = True) -> dict:
    ds = Dataset(root)
    manifest = ds.manifest
    base_seed = manifest["base_seed"]
    created = manifest["created"]  # fixed per dataset, so the output is byte-deterministic
    scenes = ds.scenes()
    records = []
    for scene in tqdm(scenes, desc="instruct", unit="scene", disable=not progress):
        records.extend(instructions_for_scene(scene, cfg, base_seed, created))
    kept = [r for r in ds.instructions() if r["origin"] != "template"]
    ds.write_instructions(kept + records)
    manifest["counts"]["instructions"] = len(kept) + len(records)
    manifest["instructions"] = {"generator": ANNOTATORS[cfg.phrasing], **asdict(cfg),
                                "count": len(records)}
    ds.write_manifest(manifest)
    return {"templated": len(records), "kept": len(kept),
            "unique": sum(r["unique"] for r in records)}
