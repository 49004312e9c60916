"""MTCM-AB on these CPUs: feature extraction, training throughput and epoch time on a 300-scene
dataset (full against the mtcm baseline, and full with the landmark relation against full, in
the same run), and inference latency for one instruction against a 40-candidate scene, cold
(with feature extraction) and warm, the warm figure against the path before the candidate cache,
timed in the same run, one call of each in turn.

    python benchmarks/bench_model.py [--dataset DIR]   # default: makes 300 boxes scenes first
    python benchmarks/bench_model.py --latency-only    # the latency alone: 6 scenes, about a minute

The accuracy protocol (>= 1,000 scenes, 4 variants x 5 seeds) is `mtcm experiment`; see README.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import torch
from PIL import Image

from model.config import ModelConfig, TrainConfig
from model.data import FeatureSet
from model.features import FeatureStore
from model.network import build
from model.predictor import Predictor
from model.train import save, train
from scenegen.dataset import Dataset

BIN = Path(sys.executable).parent
TARGET_MS = 20.0  # issue #74: a warm prediction under 20 ms
RELATION = dict(landmark_relation=1.0, landmark_attention=1.0)  # full + relations


def boxes_dataset(given: str | None, tmp: Path, scenes: int, per_target: int) -> Path:
    """The dataset a benchmark was given, or ``scenes`` boxes scenes with ``per_target``
    templated instructions per target, made under ``tmp``."""
    if given:
        return Path(given)
    root = tmp / f"d{scenes}"
    print(f"making {scenes} boxes scenes with {per_target} instructions per target ...",
          flush=True)
    subprocess.run([str(BIN / "scenegen"), "--scenes", str(scenes), "--out", str(root),
                    "--instructions", str(per_target), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    return root


def dataset_option(doc: str) -> str | None:
    """The one option of the benchmarks that run on a 300-scene dataset: --dataset DIR."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--dataset", help="a dataset with instructions (default: make 300 scenes)")
    return ap.parse_args().dataset


def options(doc: str) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--dataset", help="a dataset with instructions (default: make 300 scenes, "
                    "or 6 with --latency-only)")
    ap.add_argument("--latency-only", action="store_true",
                    help="time the predictions only, with untrained full and full+rel networks: "
                    "a prediction's cost does not depend on the weights (default: off, the "
                    "whole benchmark, about 20 minutes)")
    return ap.parse_args()


def untrained(root: Path, out: Path) -> dict[str, Path]:
    """Checkpoints of the networks that the latency is timed on, as training would write them."""
    torch.manual_seed(0)
    runs = {}
    for name, cfg in (("full", ModelConfig()), ("full+rel", ModelConfig(**RELATION))):
        model, _ = build(cfg)
        model.eval()
        (out / name).mkdir(parents=True)
        save(out / name / "best.pt", model, cfg, TrainConfig(), [str(root)], 0, 0.0, [])
        runs[name] = out / name / "best.pt"
    return runs


def latency(ds: Dataset, runs: dict[str, Path]) -> bool:
    """Cold and warm predictions with each checkpoint; True when every warm median is under the
    target.  The baseline is the path before the candidate cache: the image decoded and its
    pixels hashed, the whole network run, on torch's own thread count."""
    scene = max(ds.scenes(), key=lambda s: len(s["objects"]))
    boxes = [o["bbox"] for o in scene["objects"]]
    rng = np.random.default_rng(0)
    while len(boxes) < 40:  # pad to exactly 40 candidates with jittered copies
        x, y, w, h = boxes[int(rng.integers(len(boxes)))]
        boxes.append([max(0, x + int(rng.integers(-5, 6))), max(0, y + int(rng.integers(-5, 6))), w, h])
    boxes = boxes[:40]
    texts = [i["text"] for i in ds.instructions()[:21]]
    image = ds.image_path(scene)
    print(f"\nload average before the predictions: {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} cores; torch's threads: {torch.get_num_threads()}")
    medians = []
    for name, checkpoint in runs.items():
        fast = Predictor.from_checkpoint(checkpoint)  # the default: cache, text precision auto
        f32 = Predictor.from_checkpoint(checkpoint, text_precision="float32")
        base = Predictor.from_checkpoint(checkpoint, candidate_cache=False, threads=None,
                                         text_precision="float32")
        t = time.perf_counter()
        fast.predict(image, boxes, texts[0])
        cold = time.perf_counter() - t
        f32.predict(image, boxes, texts[0])
        base.predict(Image.open(image), boxes, texts[0])
        # Ten calls of one, ten of each other, twice: a drift in the machine's load hits all.
        # Not call by call: after a call on two threads the idle OpenMP thread spins for a while
        # and took a core from the one-thread call that followed (measured beside a training
        # job: a warm median of 50 ms call by call, where blocks of calls gave 14 to 22 ms).
        times, answers = {"fast": [], "f32": [], "base": []}, {}
        for half in (texts[1:11], texts[11:21]):
            for pred, tag in ((fast, "fast"), (f32, "f32"), (base, "base")):
                for text in half:
                    img = Image.open(image) if pred is base else image
                    t = time.perf_counter()
                    answers[tag, text] = pred.predict(img, boxes, text)["ranking"]
                    times[tag].append(time.perf_counter() - t)

        def agreement(tag):
            same = sum([r["index"] for r in answers[tag, x]] == [r["index"] for r in
                                                                answers["base", x]]
                       for x in texts[1:21])
            top = sum(answers[tag, x][0]["index"] == answers["base", x][0]["index"]
                      for x in texts[1:21])
            diff = max(abs(r["score"] - q["score"]) for x in texts[1:21]
                       for r, q in zip(answers[tag, x], answers["base", x]))
            return f"same ranking {same}/20, same top-1 {top}/20, scores within {diff:.1e}"

        warm = {k: statistics.median(v) for k, v in times.items()}
        medians.append(warm["fast"])
        print(f"\ninference ({name}), 1 instruction x 40 candidates, 20 warm calls each:\n"
              f"  cold {1000 * cold:.0f} ms (with feature extraction)\n"
              f"  warm median {1000 * warm['fast']:.1f} ms, max {1000 * max(times['fast']):.1f} ms"
              f" (text in {fast.text.precision}); against the baseline: {agreement('fast')}\n"
              f"  the cache, text in float32: median {1000 * warm['f32']:.1f} ms, max "
              f"{1000 * max(times['f32']):.1f} ms ({warm['f32'] / warm['fast']:.2f} x); "
              f"{agreement('f32')}\n"
              f"  baseline, before the candidate cache, text in float32: median "
              f"{1000 * warm['base']:.1f} ms, max {1000 * max(times['base']):.1f} ms "
              f"({warm['base'] / warm['fast']:.2f} x the warm median)")
    ok = max(medians) < TARGET_MS / 1000
    print(f"\ntarget: [{'ok' if ok else 'MISSED'}] warm 40-candidate prediction under "
          f"{TARGET_MS:.0f} ms (full and full+rel)")
    return ok


def main() -> int:
    args = options(__doc__)
    tmp = Path(tempfile.mkdtemp(prefix="bench-model-"))
    try:
        if args.latency_only:
            root = boxes_dataset(args.dataset, tmp, 6, 3)
            return 0 if latency(Dataset(root), untrained(root, tmp)) else 1
        root = boxes_dataset(args.dataset, tmp, 300, 3)
        ds = Dataset(root)
        n_cand = sum(len(s["objects"]) for s in ds.scenes())
        n_ins = len(ds.instructions())
        cache = tmp / "cache"
        t = time.perf_counter()
        store = FeatureStore(root, 50, cache_dir=cache, progress=False)
        fs = FeatureSet(store)
        extract = time.perf_counter() - t
        print(f"\nfeatures: {n_cand} candidates (2 crops each) and {n_ins} instructions in "
              f"{extract:.1f} s ({n_cand / extract:.0f} candidates/s incl. text)")
        n_train = len(fs.samples("train"))
        rows = []
        for name, cfg in (("mtcm", ModelConfig(variant="mtcm")), ("full", ModelConfig()),
                          ("full+rel", ModelConfig(**RELATION))):
            t = time.perf_counter()
            train([root], cfg, TrainConfig(epochs=1), tmp / name, progress=False, sets=[fs])
            secs = time.perf_counter() - t
            rows.append((name, secs, n_train / secs))
        print(f"\ntraining, one epoch of {n_train} samples (batch 32, cpu preset, 2 cores):")
        print(f"  {'variant':<10}{'seconds':>9}{'samples/s':>11}")
        for v, secs, rate in rows:
            print(f"  {v:<10}{secs:>9.1f}{rate:>11.1f}")
        print(f"  full = {rows[1][2] / rows[0][2]:.2f} x the mtcm baseline's throughput; "
              f"full+rel (--landmark-relation 1 --landmark-attention 1) = "
              f"{rows[2][2] / rows[1][2]:.2f} x full's")
        return 0 if latency(ds, {n: tmp / n / "best.pt" for n in ("full", "full+rel")}) else 1
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
