"""MTCM-AB on these CPUs: feature extraction, training throughput and epoch time on a 300-scene
dataset (full against the mtcm baseline, and full with the landmark relation against full, in
the same run), and inference latency for one
instruction against a 40-candidate scene, cold (with feature extraction) and warm.

    python benchmarks/bench_model.py [--dataset DIR]   # default: makes 300 boxes scenes first

The accuracy protocol (>= 1,000 scenes, 4 variants x 5 seeds) is `mtcm experiment`; see README.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from model.config import ModelConfig, TrainConfig
from model.data import FeatureSet
from model.features import FeatureStore
from model.predictor import Predictor
from model.train import train
from scenegen.dataset import Dataset

BIN = Path(sys.executable).parent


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


def main() -> int:
    given = dataset_option(__doc__)
    tmp = Path(tempfile.mkdtemp(prefix="bench-model-"))
    try:
        root = boxes_dataset(given, tmp, 300, 3)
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
        relation = dict(landmark_relation=1.0, landmark_attention=1.0)  # full + relations
        for name, cfg in (("mtcm", ModelConfig(variant="mtcm")), ("full", ModelConfig()),
                          ("full+rel", ModelConfig(**relation))):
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

        scene = max(ds.scenes(), key=lambda s: len(s["objects"]))
        boxes = [o["bbox"] for o in scene["objects"]]
        rng = np.random.default_rng(0)
        while len(boxes) < 40:  # pad to exactly 40 candidates with jittered copies
            x, y, w, h = boxes[int(rng.integers(len(boxes)))]
            boxes.append([max(0, x + int(rng.integers(-5, 6))), max(0, y + int(rng.integers(-5, 6))), w, h])
        boxes = boxes[:40]
        texts = [i["text"] for i in ds.instructions()[:21]]
        image = ds.image_path(scene)
        medians = []
        for name in ("full", "full+rel"):
            pred = Predictor.from_checkpoint(tmp / name / "best.pt")
            t = time.perf_counter()
            pred.predict(image, boxes, texts[0])
            cold = time.perf_counter() - t
            warm = []
            for text in texts[1:]:
                t = time.perf_counter()
                pred.predict(image, boxes, text)
                warm.append(time.perf_counter() - t)
            medians.append(statistics.median(warm))
            print(f"\ninference ({name}), 1 instruction x 40 candidates: cold {1000 * cold:.0f} ms "
                  f"(with feature extraction), warm median {1000 * medians[-1]:.1f} ms, warm max "
                  f"{1000 * max(warm):.1f} ms")
        ok = max(medians) < 0.050
        print(f"\ntarget: [{'ok' if ok else 'MISSED'}] warm 40-candidate prediction under 50 ms "
              "(full and full+rel)")
        return 0 if ok else 1
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
