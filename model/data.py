"""Samples (an instruction with all candidates of its scene) and their batches, from cached
features only."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .features import FeatureStore, source_slot


@dataclass
class Sample:
    dataset: int  # which of the training datasets
    instruction: dict
    scene: dict
    target: int  # index of the target among scene["objects"]
    source: int  # source slot of the target


class FeatureSet:
    """Features and samples of one dataset folder."""

    def __init__(self, store: FeatureStore, index: int = 0):
        self.store = store
        self.feats = store.load()
        self.scenes = store.ds.scene_index()
        self.index = index

    def samples(self, split: str | None) -> list[Sample]:
        out = []
        for r in self.store.ds.instructions():
            scene = self.scenes.get(r["scene_id"])
            if scene is None or (split and r["split"] != split):
                continue
            ids = [o["object_id"] for o in scene["objects"]]
            if r["target_id"] not in ids or r["instruction_id"] not in self.feats["text"]:
                continue
            out.append(Sample(self.index, r, scene, ids.index(r["target_id"]),
                              source_slot(scene, r["source_id"])))
        return out


def collate(samples: list[Sample], sets: list[FeatureSet]) -> dict[str, torch.Tensor]:
    texts = [sets[s.dataset].feats["text"][s.instruction["instruction_id"]] for s in samples]
    T = max(len(t) for t in texts)
    D = texts[0].shape[1]
    tokens = np.zeros((len(samples), T, D), dtype=np.float32)  # (B, T, D) zero-padded
    for i, t in enumerate(texts):
        tokens[i, : len(t)] = t
    f_t, f_c, x_r, owner, slots = [], [], [], [], []
    for b, s in enumerate(samples):
        fs = sets[s.dataset].feats
        for o in s.scene["objects"]:
            key = (s.scene["scene_id"], o["object_id"])
            f_t.append(fs["target"][key])
            f_c.append(fs["context"][key])
            x_r.append(fs["relation"][key])
            owner.append(b)
            slots.append(source_slot(s.scene, o["source_id"]))
    return {"tokens": torch.from_numpy(tokens),
            "lengths": torch.tensor([len(t) for t in texts]),
            "f_t": torch.from_numpy(np.stack(f_t).astype(np.float32)),  # (M, Dt)
            "f_c": torch.from_numpy(np.stack(f_c).astype(np.float32)),  # (M, C, h, w)
            "x_r": torch.from_numpy(np.stack(x_r)),  # (M, R)
            "owner": torch.tensor(owner),  # (M,)
            "target": torch.tensor([s.target for s in samples]),  # (B,) index within the sample
            "source": torch.tensor([s.source for s in samples]),  # (B,)
            "slots": torch.tensor(slots)}  # (M,) source slot of every candidate


def subset(batch: dict[str, torch.Tensor], keep: torch.Tensor) -> dict[str, torch.Tensor]:
    """The batch restricted to the candidates ``keep`` (sorted indices); the per-sample entries
    (tokens, lengths, target, source) are unchanged, so ``target`` must not be used on it."""
    out = dict(batch)
    for k in ("f_t", "f_c", "x_r", "owner", "slots"):
        out[k] = batch[k][keep]  # (M', ...)
    return out
