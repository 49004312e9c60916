"""Training, evaluation and prediction for MTCM-AB on cached features."""
from __future__ import annotations

import math
import os
import random
import sys
import time
from collections import Counter, defaultdict
from dataclasses import asdict, fields, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from scenegen.dataset import Dataset

from .config import ModelConfig, TrainConfig
from .data import FeatureSet, Sample, collate, collate_negatives, landmarks, scored_split, subset
from .features import BOX_SLOTS, FeatureStore
from .gap import same_target_gap
from .network import build
from .progress import ProgressFile


def seed_everything(seed: int) -> torch.Generator:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    return torch.Generator().manual_seed(seed)


def forward(model, batch, keep=None, keys=None):
    dtype = next(model.parameters()).dtype  # features are float32; a float64 model casts them
    neg = batch.get("neg_tokens")
    return model(batch["tokens"].to(dtype), batch["lengths"], batch["f_t"].to(dtype),
                 batch["f_c"].to(dtype), batch["x_r"].to(dtype), batch["owner"], keep,
                 None if neg is None else neg.to(dtype), batch.get("neg_lengths"), keys)


def mine_negatives(model, criterion, batch, seeds):
    """Hard-negative mining in a gradient-free pass over every candidate, then the batch cut to
    each sample's target, hardest negative j and random negative k (``keep``; the relation head
    still looks at every candidate).  The five loss terms only
    ever look at those three, so the result is the same objective at a third of the cost (the
    backward pass over all candidates of a 40-object scene dominated an epoch).  The mining pass
    runs in eval mode, as hard-negative miners usually do, so dropout does not pick j.
    Also returns that pass's v of every candidate: the landmark relation's keys."""
    was = model.training
    model.eval()
    with torch.no_grad():
        res = forward(model, batch)
    score = res["score"]  # (M,)
    model.train(was)
    pos, j, k, has = criterion.negatives(score, batch["owner"], batch["target"], seeds)
    keep = torch.unique(torch.cat([pos, j, k]))  # (M',) sorted
    where = torch.full((len(batch["owner"]),), -1, dtype=torch.long)
    where[keep] = torch.arange(len(keep))
    return keep, subset(batch, keep), (where[pos], where[j], where[k], has), res["v"]


@torch.no_grad()
def score_samples(model, samples: list[Sample], sets, batch_size: int = 64):
    """Per sample: candidate scores (list) and predicted source slot of the top candidate."""
    model.eval()
    out = []
    for i in range(0, len(samples), batch_size):
        chunk = samples[i:i + batch_size]
        batch = collate(chunk, sets)
        res = forward(model, batch)
        for b, s in enumerate(chunk):
            idx = torch.nonzero(batch["owner"] == b).squeeze(1)
            scores = res["score"][idx]
            top = int(torch.argmax(scores))
            slot = int(torch.argmax(res["source_logits"][idx[top]]))
            out.append((scores.tolist(), top, slot))
    return out


def evaluate(model, samples: list[Sample], sets) -> dict:
    """Top-1 target and source accuracy, overall and per tag and origin, with confusions."""
    return summarise(samples, score_samples(model, samples, sets))


# What a templated instruction's frame can name, and the object field that holds it.
NAMED = {"category": "category", "color": "color", "size": "size", "source": "source_id"}


def summarise(samples: list[Sample], scored: list[tuple]) -> dict:
    """``scored`` as ``score_samples`` gives it.  ``by_named``: for each attribute an
    instruction's frame names, how often the chosen object shares it with the target; it says
    which part of an instruction a model misses (instructions without a frame, such as people's,
    are left out of it)."""
    hits, src_hits, named = [], [], defaultdict(list)
    by_tag, by_origin, by_layout = defaultdict(list), defaultdict(list), defaultdict(list)
    src_by_origin = defaultdict(list)
    confusions = Counter()
    for s, (_, top, slot) in zip(samples, scored):
        ok = top == s.target
        hits.append(ok)
        src_hits.append(slot == s.source)
        for tag in s.instruction.get("tags", []) or ["(none)"]:
            by_tag[tag].append(ok)
        by_origin[s.instruction["origin"]].append(ok)
        src_by_origin[s.instruction["origin"]].append(slot == s.source)
        by_layout[s.scene["layout"]].append(ok)
        t, p = s.scene["objects"][s.target], s.scene["objects"][top]
        for key, attr in NAMED.items():
            if (s.instruction.get("frame") or {}).get(key):
                named[key].append(p.get(attr) == t.get(attr))
        if not ok:
            confusions[(f"{t['color']} {t['category']}", f"{p['color']} {p['category']}")] += 1
    mean = lambda xs: float(np.mean(xs)) if xs else float("nan")  # noqa: E731
    gap = same_target_gap([(s.scene["scene_id"], s.scene["objects"][s.target]["object_id"])
                           for s in samples], [s.instruction["origin"] for s in samples], hits)
    return {"n": len(samples), "top1": mean(hits), "source": mean(src_hits),
            "same_targets": gap,
            "by_tag": {k: {"n": len(v), "top1": mean(v)} for k, v in sorted(by_tag.items())},
            "by_origin": {k: {"n": len(v), "top1": mean(v), "source": mean(src_by_origin[k])}
                          for k, v in sorted(by_origin.items())},
            "by_layout": {k: {"n": len(v), "top1": mean(v)} for k, v in sorted(by_layout.items())},
            "by_named": {k: {"n": len(v), "shared": mean(v)} for k, v in named.items()},
            "confusions": [{"target": a, "chosen": b, "count": c}
                           for (a, b), c in confusions.most_common(10)]}


def load_sets(roots, delta_c: int, progress: bool = True, **store_kw) -> list[FeatureSet]:
    return [FeatureSet(FeatureStore(r, delta_c, progress=progress, **store_kw), i)
            for i, r in enumerate(roots)]


def encoder_kw(tcfg: TrainConfig) -> dict:
    """The FeatureStore settings a run was trained with (stored in its checkpoint)."""
    return {"text_path": tcfg.text_encoder, "backbone": tcfg.backbone,
            "vision_weights": tcfg.vision_weights}


ADAPTED = "vision-adapted.pth"  # the run folder's adapted encoder (TrainConfig.adapt_vision)


def adapted(roots, tcfg: TrainConfig, out: Path, progress: bool = True) -> TrainConfig:
    """``tcfg`` with ``vision_weights`` set to an encoder adapted on ``roots`` (``ADAPTED`` in
    the run folder, made with the run's seed, or kept from a run that stopped after making it).
    The checkpoint records its absolute path; ``load_checkpoint`` finds it beside the checkpoint
    of a run folder that moved."""
    from .adapt import adapt_vision, labels
    from .config import AdaptConfig
    if tcfg.backbone != "efficientnet-lite0":
        raise ValueError(f"adapting the vision encoder needs --backbone efficientnet-lite0, not "
                         f"{tcfg.backbone} (or train with --no-adapt-vision)")
    path = (out / ADAPTED).resolve()
    labelled = sum(labels(o) is not None for root in roots
                   for sc in Dataset(root).scenes() if sc["split"] == "train"
                   for o in sc["objects"])
    if not path.is_file() and not labelled:  # PFN-PIC's objects carry no labels
        print("mtcm train: no object in the train splits names its category and colour, so the "
              "vision encoder stays ImageNet's", file=sys.stderr)
        return replace(tcfg, adapt_vision=False)
    if not path.is_file():
        if distributed()[0] > 1:  # every rank would write the same file
            raise ValueError("distributed training does not adapt the vision encoder: run `mtcm "
                             "adapt-vision DATASET... --out FILE` first and train with "
                             "--vision-weights FILE --no-adapt-vision")
        adapt_vision(roots, path, AdaptConfig(seed=tcfg.seed), tcfg.vision_weights, progress)
    return replace(tcfg, vision_weights=str(path))


def fit_dims(cfg: ModelConfig, sets: list[FeatureSet]) -> ModelConfig:
    """The network's input widths from the features themselves (MiniLM 384 or bert-large 1024;
    EfficientNet-Lite0 1280 + 64 or ResNet-50 2048 + 64; context 112 or 1024 channels)."""
    f = sets[0].feats
    text = next(iter(f["text"].values()))
    target = next(iter(f["target"].values()))
    context = next(iter(f["context"].values()))
    return cfg.with_(text_dim=int(text.shape[1]), target_dim=int(target.shape[0]),
                     context_channels=int(context.shape[0]), context_size=int(context.shape[1]))


def train(roots: list[str], cfg: ModelConfig, tcfg: TrainConfig, out: str | Path,
          progress: bool = True, resume: bool = False, sets=None,
          checkpoint_seconds: float | None = 600.0,
          progress_file: str | Path | None = None) -> dict:
    """Train on the train splits of ``roots``, validate on their val splits each epoch, keep
    the best checkpoint (``best.pt``) and the last (``last.pt``, for resume).

    ``last.pt`` is also written inside an epoch once ``checkpoint_seconds`` have passed since
    the last one (None: at epoch ends only), because an epoch over a large dataset takes an
    hour here and a run killed in it would lose that hour.  Such a checkpoint holds the next
    batch's index, the epoch's running loss sums and the generator as the epoch began (its
    batch order is drawn again from it), so a run resumed from it equals one never stopped.

    ``progress_file``: where the run is, written now and then as JSON (``progress.ProgressFile``)
    for a process that shows the progress of runs it cannot draw itself (``mtcm experiment
    --jobs``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if tcfg.adapt_vision and sets is None:
        tcfg = adapted(roots, tcfg, out, progress)
    sets = sets or load_sets(roots, tcfg.delta_c, progress, **encoder_kw(tcfg))
    # Seed after the features: building a cache loads encoders, which draws from torch's RNG,
    # and a run must not depend on whether its features were cached already.
    gen = seed_everything(tcfg.seed)
    train_s = [s for fs in sets for s in fs.samples("train")]
    val_s = [s for fs in sets for s in fs.samples("val")] or train_s
    if not train_s:
        raise ValueError("no training samples: the datasets have no train-split instructions "
                         "(run `scenegen instruct` or import PFN-PIC)")
    cfg = fit_dims(cfg, sets)
    from .identity import trained_on
    seen = trained_on(roots, sets)  # in every checkpoint: which scenes this run learnt from
    model, criterion = build(cfg)
    if tcfg.float64:
        model.double()
    world, rank = distributed()
    opt = torch.optim.Adam(model.parameters(), lr=tcfg.lr, betas=tcfg.betas,
                           weight_decay=tcfg.weight_decay)
    start, best, history, stale, inside = 0, -1.0, [], 0, None
    if resume and (out / "last.pt").exists():
        ck = torch.load(out / "last.pt", weights_only=False)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        start, best, history, stale = ck["epoch"] + 1, ck["best"], ck["history"], ck["stale"]
        if "step" in ck:  # written inside that epoch: go on from its next batch
            start, inside = ck["epoch"], ck
        gen.set_state(ck["generator"])
        torch.set_rng_state(ck["torch_rng"])
    net = model
    if world > 1:  # DDP averages gradients over processes after each backward
        net = torch.nn.parallel.DistributedDataParallel(model)
    progress = progress and rank == 0
    reporter = ProgressFile(progress_file) if progress_file is not None and rank == 0 else None
    saved_at = time.monotonic()
    for epoch in range(start, tcfg.epochs):
        model.train()
        epoch_gen = gen.get_state()  # what a checkpoint inside this epoch stores
        order = torch.randperm(len(train_s), generator=gen).tolist()
        totals, first = Counter(), 0
        if inside is not None:
            totals, first, inside = Counter(inside["totals"]), inside["step"], None
        steps = math.ceil(len(order) / tcfg.batch_size)  # batches an epoch, the last one short
        bar = tqdm(range(first, steps), desc=f"epoch {epoch + 1}/{tcfg.epochs}", initial=first,
                   total=steps, disable=not progress, leave=False)
        for b in bar:
            i = b * tcfg.batch_size
            for group in opt.param_groups:
                group["lr"] = learning_rate(tcfg, epoch * steps + b, tcfg.epochs * steps)
            positions = list(range(i, min(i + tcfg.batch_size, len(order))))
            if len(positions) < 2 * world:
                continue  # batch norm needs two samples in every process
            mine = positions[rank::world]  # this process's share of the global batch
            chunk = [train_s[order[q]] for q in mine]
            batch = collate(chunk, sets, cfg.negation_relation, kin=bool(cfg.kin_comparison))
            seeds = [tcfg.seed * 1_000_003 + epoch * 100_003 + q for q in mine]
            keep, small, pairs, keys = mine_negatives(model, criterion, batch, seeds)
            if criterion.negative_k == "instruction":
                batch.update(collate_negatives(chunk, sets, seeds))
            # J_lsrc averages over box samples, which the processes need not share equally:
            # each scales its mean to the global batch's count (loss.MTCMLoss.loss_lsrc).
            boxes = sum(train_s[order[q]].source < len(BOX_SLOTS) for q in positions)
            named = (sum(any(landmarks(train_s[order[q]], cfg.negation_relation))
                         for q in positions)
                     if cfg.landmark_attention else 0)  # J_lm's samples, likewise
            framed = sum(len(train_s[order[q]].scene["objects"]) for q in positions
                         if train_s[order[q]].instruction.get("frame"))  # J_rel's candidates
            share = len(mine) / len(positions)
            losses = criterion(forward(net, batch, keep, keys), small["owner"], None,
                               small["source"],
                               pairs=pairs, neg_has=batch.get("neg_has"),
                               box_count=boxes * share,
                               landmarks=(batch["owner"], batch["landmark"]),
                               landmark_count=named * share,
                               relations=(batch["holds"], batch["holds_known"]),
                               relation_count=framed * share,
                               comparisons=((batch["like"], batch["compare"],
                                             batch["compare_known"], batch["compare_position"])
                                            if cfg.kin_comparison else None),
                               comparison_count=framed * share)
            opt.zero_grad()
            # Scaled so that DDP's average over processes is the global batch's mean gradient.
            (losses["total"] * (len(mine) * world / len(positions))).backward()
            opt.step()
            totals.update({k: v.item() * len(chunk) for k, v in losses.items()})
            bar.set_postfix(loss=f"{losses['total'].item():.3f}")
            if reporter:
                reporter.batch(epoch + 1, tcfg.epochs, b + 1, steps, losses["total"].item())
            if (rank == 0 and checkpoint_seconds is not None and b + 1 < steps
                    and time.monotonic() - saved_at >= checkpoint_seconds):
                save(out / "last.pt", model, cfg, tcfg, roots, epoch, best, history, opt, stale,
                     epoch_gen, inside={"step": b + 1, "totals": dict(totals)}, seen=seen)
                saved_at = time.monotonic()
        val = evaluate(model, val_s, sets)
        history.append({"epoch": epoch + 1, "val_top1": val["top1"],
                        **{f"loss_{k}": v / len(train_s) for k, v in totals.items()}})
        if progress:
            tqdm.write(f"epoch {epoch + 1}: loss {history[-1]['loss_total']:.4f}  "
                       f"val top-1 {val['top1']:.3f}  source {val['source']:.3f}")
        if reporter:
            reporter.epoch_end(epoch + 1, val["top1"])
        stale = 0 if val["top1"] > best else stale + 1
        if val["top1"] > best:
            best = val["top1"]
            if rank == 0:
                save(out / "best.pt", model, cfg, tcfg, roots, epoch, best, history, seen=seen)
        if rank == 0:
            save(out / "last.pt", model, cfg, tcfg, roots, epoch, best, history, opt, stale,
                 gen.get_state(), seen=seen)
            saved_at = time.monotonic()
        if stale >= tcfg.patience:
            break
    return {"best_val_top1": best, "epochs": len(history), "history": history}


def learning_rate(tcfg: TrainConfig, step: int, total: int) -> float:
    """The rate at a step, from the step alone, so that a resumed run follows the same curve.
    ``cosine`` ends near 0 at the run's last step; its curve is set by ``epochs``, so resuming
    with more epochs bends the rest of it."""
    if tcfg.lr_schedule == "constant":
        return tcfg.lr
    return tcfg.lr * 0.5 * (1.0 + math.cos(math.pi * step / max(1, total)))


def distributed() -> tuple[int, int]:
    """(world size, rank); under torchrun, joins the gloo process group (CPU)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("gloo")
    if world > 1:
        return torch.distributed.get_world_size(), torch.distributed.get_rank()
    return 1, 0


def save(path, model, cfg, tcfg, roots, epoch, best, history, opt=None, stale=0,
         gen_state=None, inside=None, seen=None):
    """``opt`` and ``gen_state`` for a resumable checkpoint; ``inside`` ({step, totals}) for
    one written part way through ``epoch``; ``seen``: ``identity.trained_on``, the training
    scenes (a checkpoint without it, written by an older fetchlab, still loads)."""
    ck = {"model": model.state_dict(), "config": cfg.to_dict(), "train": asdict(tcfg),
          "datasets": [str(r) for r in roots], "epoch": epoch, "best": best, "history": history,
          "stale": stale, **(inside or {}), **({"trained_on": seen} if seen is not None else {})}
    if opt is not None:
        ck.update(optimizer=opt.state_dict(), generator=gen_state,
                  torch_rng=torch.get_rng_state())
    tmp = Path(path).with_suffix(".tmp")
    torch.save(ck, tmp)
    tmp.replace(path)


# ModelConfig fields added with a new default: the value of a checkpoint written before them.
BEFORE_THEIR_TIME = {"language_source": 0.0, "relation_language": "l"}


def load_checkpoint(path):
    ck = torch.load(path, weights_only=False)
    for name, cls in (("config", ModelConfig), ("train", TrainConfig)):
        unknown = set(ck[name]) - {f.name for f in fields(cls)}
        if unknown:  # written by a newer fetchlab: refuse rather than guess what they meant
            raise ValueError(f"checkpoint {path} has {cls.__name__} settings this version does "
                             f"not know: {', '.join(sorted(unknown))}; upgrade fetchlab")
    # Settings a checkpoint predates take the value it was trained with, not today's default.
    cfg = ModelConfig(**{**BEFORE_THEIR_TIME, **ck["config"]})
    model, _ = build(cfg)
    model.load_state_dict(ck["model"])
    model.eval()
    tcfg = TrainConfig(**{k: tuple(v) if isinstance(v, list) else v
                          for k, v in ck["train"].items()})
    beside = Path(path).parent / ADAPTED
    if tcfg.vision_weights and not Path(tcfg.vision_weights).is_file() and beside.is_file() \
            and Path(tcfg.vision_weights).name == ADAPTED:  # the run folder moved
        tcfg = replace(tcfg, vision_weights=str(beside))
    return model, cfg, tcfg, ck


def predict(checkpoint, root, run: str, split: str | None = "test", progress: bool = True) -> Path:
    """Write predictions/<run>.jsonl for the dataset's instructions (one split or all), and
    predictions/<run>.json beside it: the checkpoint's identity (model/identity.py)."""
    from .identity import sidecar, write_sidecar
    model, cfg, tcfg, ck = load_checkpoint(checkpoint)
    (fs,) = load_sets([root], tcfg.delta_c, progress, **encoder_kw(tcfg))
    samples = scored_split([fs], split)  # before anything is written
    records = []
    from .features import source_slot
    for s, (scores, top, slot) in zip(samples, score_samples(model, samples, [fs])):
        objs = s.scene["objects"]
        by_slot = {source_slot(s.scene, src["source_id"]): src["source_id"]
                   for src in s.scene["sources"]}
        records.append({"instruction_id": s.instruction["instruction_id"],
                        "scene_id": s.scene["scene_id"], "run": run,
                        "predicted_target_id": objs[top]["object_id"],
                        "predicted_source_id": by_slot.get(slot, objs[top]["source_id"]),
                        "scores": {o["object_id"]: round(float(v), 5)
                                   for o, v in zip(objs, scores)}})
    Dataset(root).write_predictions(run, records)
    write_sidecar(root, run, sidecar(checkpoint, ck, cfg, tcfg, root, run, split, len(records)))
    return Path(root) / "predictions" / f"{run}.jsonl"
