"""Adapting the vision encoder to a dataset's renders (not in the paper; opt-in).

ImageNet features tell PyBullet's untextured daily objects apart poorly: a linear probe on
frozen EfficientNet-Lite0 features (with the colour histogram) names the category of 78 % of the
objects of ds1000's val scenes and the colour of 85 %; on the adapted encoder's, 89 % and 96 %
(benchmarks/probes/probe_target_features.py, docs/model.md).  The scenes carry every object's category and
colour, so the blocks after the context block are fine-tuned to name both on the train split's
object crops, and the result is written as an ordinary state dict.  Trained with it
(``mtcm train --vision-weights FILE``), the encoder is frozen again like any other: its
target features are cached under a key of the file's content, its context features under one
of the blocks up to the context block (features.FeatureStore._context_id).

Blocks up to ``VisionEncoder.context_block`` stay as they are by default, so that nCAB's context
map keeps its meaning; ``AdaptConfig.from_block`` moves the cut lower, and the context map (the
context block's output) is then adapted too.  The crops go through the frozen blocks once (their
output is computed before the first epoch, and each epoch runs the rest of the network only).
"""
from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

import torch
import torch.nn as nn
import torch.nn.functional as F
from tqdm import tqdm

from .config import AdaptConfig
from .features import FeatureStore

ATTRIBUTES = ("category", "color")


class Heads(nn.Module):
    """One linear classifier per attribute on the pooled final features."""

    def __init__(self, dim: int, vocab: dict[str, list[str]]):
        super().__init__()
        self.heads = nn.ModuleDict({a: nn.Linear(dim, len(v)) for a, v in vocab.items()})

    def forward(self, f: torch.Tensor) -> dict[str, torch.Tensor]:
        return {a: head(f) for a, head in self.heads.items()}  # (N, classes) each


UNLABELLED = {None, "", "unknown"}  # mtcm import-pfnpic writes "unknown": PFN-PIC names neither


def labels(o: dict) -> dict | None:
    """An object's {attribute: value}, or None where it lacks one (an imported PFN-PIC object)."""
    got = {a: o.get(a) for a in ATTRIBUTES}
    return None if UNLABELLED & set(got.values()) else got


def labelled_crops(roots, splits=("train", "val")):
    """(split, crop, {attribute: value}) for every object of the splits' scenes that has all
    ATTRIBUTES, and how many objects those scenes hold."""
    stores = [FeatureStore(root, progress=False) for root in roots]
    chosen = [[s for s in st.ds.scenes() if s["split"] in splits] for st in stores]

    def crops():
        for store, scenes in zip(stores, chosen):
            objects = {(s["scene_id"], o["object_id"]): (s["split"], o) for s in scenes
                       for o in s["objects"]}
            for key, crop in store._crops(None, scenes):
                split, o = objects[key]
                if (known := labels(o)) is not None:
                    yield split, crop, known
    return crops(), sum(len(s["objects"]) for scenes in chosen for s in scenes)


class Adapter:
    """The backbone cut before block ``cut`` (default: the one after the context block):
    ``stem`` (frozen, run once per crop) and ``rest`` (fine-tuned), whose pooled output is what
    ``target_features`` pools."""

    def __init__(self, encoder, cut: int | None = None):
        if encoder.backbone != "efficientnet-lite0":
            raise ValueError("adapt-vision fine-tunes EfficientNet-Lite0 only, "
                             f"not {encoder.backbone}")
        self.enc, self.net = encoder, encoder.net
        self.cut = encoder.context_block + 1 if cut is None else cut
        if not 1 <= self.cut < len(self.net._blocks):
            n = len(self.net._blocks)
            raise ValueError(f"the first fine-tuned block must lie in 1..{n - 1}"
                             f" (EfficientNet-Lite0 has {n}), got {self.cut}")

    @torch.no_grad()
    def stem(self, crops) -> torch.Tensor:
        n = self.net
        h = n._swish(n._bn0(n._conv_stem(self.enc._tensor(crops, self.enc.target_px, True))))
        for block in n._blocks[: self.cut]:
            h = block(h)
        return h  # (N, 112, 10, 10) for 160 px crops at the default cut

    def rest(self, h: torch.Tensor) -> torch.Tensor:
        n = self.net
        for block in n._blocks[self.cut:]:
            h = block(h)
        return n._swish(n._bn1(n._conv_head(h))).mean(dim=(2, 3))  # (N, 1280)

    def trainable(self) -> list[nn.Parameter]:
        n = self.net
        mods = list(n._blocks[self.cut:]) + [n._conv_head, n._bn1]
        return [p for m in mods for p in m.parameters()]


def adapt_vision(roots, out: str | Path, cfg: AdaptConfig = AdaptConfig(),
                 weights: str | None = None, progress: bool = True) -> dict:
    """Fine-tune on the train splits of ``roots``, score on their val splits after each epoch,
    write the state dict to ``out`` and a report beside it (``out`` + ".json")."""
    from .encoders import VisionEncoder
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)  # before minutes of work, not after
    adapter = Adapter(VisionEncoder("efficientnet-lite0", weights), cfg.from_block)
    data = {"train": ([], []), "val": ([], [])}
    batch = []

    def flush():
        h = adapter.stem([c for _, c, _ in batch]).to(torch.float16)  # half: 22 KB a crop
        for (split, _, lab), x in zip(batch, h):
            data[split][0].append(x)
            data[split][1].append(lab)
        batch.clear()

    t0 = time.time()
    items, total = labelled_crops(roots)
    for item in tqdm(items, total=total, desc="crops", disable=not progress):
        batch.append(item)
        if len(batch) == 64:
            flush()
    if batch:
        flush()
    if not data["train"][0]:
        raise ValueError("no labelled objects in the train splits of "
                         f"{', '.join(map(str, roots))}: adapt-vision needs scenes whose "
                         "objects carry a category and a colour (scenegen's do)")
    vocab = {a: sorted({lab[a] for lab in data["train"][1]}) for a in ATTRIBUTES}
    tensors = {}
    for split, (xs, labs) in data.items():
        if xs:
            ys = torch.tensor([[vocab[a].index(lab[a]) if lab[a] in vocab[a] else -100
                                for a in ATTRIBUTES] for lab in labs])  # (N, A); -100: unseen
            tensors[split] = (torch.stack(xs), ys)
    gen = torch.Generator().manual_seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    heads = Heads(1280, vocab)
    params = adapter.trainable()
    for p in adapter.net.parameters():
        p.requires_grad_(False)
    for p in params:
        p.requires_grad_(True)
    opt = torch.optim.Adam([{"params": params, "lr": cfg.lr},
                            {"params": heads.parameters(), "lr": cfg.head_lr}])
    X, Y = tensors["train"]
    history = []
    for epoch in range(cfg.epochs):
        adapter.net.train()
        order = torch.randperm(len(X), generator=gen)
        flips = torch.rand(len(X), generator=gen) < (0.5 if cfg.flip else 0.0)
        summed = 0.0
        for i in tqdm(range(0, len(X), cfg.batch_size), desc=f"adapt {epoch + 1}/{cfg.epochs}",
                      disable=not progress, leave=False):
            b = order[i:i + cfg.batch_size]
            x = X[b].float()  # (b, C, h, w)
            x = torch.where(flips[b, None, None, None], x.flip(-1), x)
            logits = heads(adapter.rest(x))
            loss = sum(F.cross_entropy(logits[a], Y[b, n], ignore_index=-100)
                       for n, a in enumerate(ATTRIBUTES))
            opt.zero_grad()
            loss.backward()
            opt.step()
            summed += loss.item() * len(b)
        row = {"epoch": epoch + 1, "loss": summed / len(X)}
        if "val" in tensors:
            val = score(adapter, heads, *tensors["val"])
            row.update({f"val_{a}": acc for a, acc in val.items()})
        history.append(row)
        if progress:
            shown = {k: "n/a" if v is None else format(v, ".4g") for k, v in row.items()}
            print(f"adapt epoch {epoch + 1}: " + ", ".join(f"{k} {v}" for k, v in shown.items()
                                                       if k != "epoch"))
    adapter.net.eval()
    tmp = out.with_name(out.name + ".tmp")
    torch.save(adapter.net.state_dict(), tmp)
    tmp.replace(out)  # a crash leaves no half-written weights under the name training reads
    report = {"config": asdict(cfg), "datasets": [str(r) for r in roots],
              "base_weights": adapter.enc.weights, "vocab": vocab,
              "objects": {s: len(t[0]) for s, t in tensors.items()}, "history": history,
              "seconds": round(time.time() - t0, 1)}
    out.with_name(out.name + ".json").write_text(json.dumps(report, indent=2))
    return report


@torch.no_grad()
def score(adapter: Adapter, heads: Heads, X: torch.Tensor, Y: torch.Tensor) -> dict:
    """Accuracy per attribute on (X, Y), in eval mode."""
    adapter.net.eval()
    logits = [heads(adapter.rest(X[i:i + 256].float())) for i in range(0, len(X), 256)]
    out = {}
    for n, a in enumerate(ATTRIBUTES):
        pred = torch.cat([lg[a] for lg in logits]).argmax(1)
        known = Y[:, n] >= 0
        # None, not NaN, where no val object has a value the train split taught: JSON has no NaN.
        out[a] = float((pred[known] == Y[known, n]).float().mean()) if known.any() else None
    return out
