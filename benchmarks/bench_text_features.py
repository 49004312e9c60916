"""Text features: the cache's build (each distinct text once, in batches of like length) against
the baseline it replaced (every instruction in file order, 64 a batch), in the same run.

    python benchmarks/bench_text_features.py [--dataset DIR]   # default: makes 300 boxes scenes

Prints both times, instructions per second, the speed-up, and the largest difference between
the two builds' values (each build's padding moves a float16 value by one step at most).
"""
from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_model import boxes_dataset, dataset_option  # noqa: E402

from model.features import TEXT_BATCH, FeatureStore  # noqa: E402
from scenegen.dataset import Dataset  # noqa: E402


def file_order(enc, records) -> dict:
    """The build before 2026-12-18: batches of TEXT_BATCH in file order, repeats encoded again."""
    feats = {}
    for i in range(0, len(records), TEXT_BATCH):
        chunk = records[i:i + TEXT_BATCH]
        feats.update((r["instruction_id"], f)
                     for r, f in zip(chunk, enc.encode([r["text"] for r in chunk])))
    return feats


def main() -> int:
    given = dataset_option(__doc__)
    tmp = Path(tempfile.mkdtemp(prefix="bench-text-"))
    try:
        root = boxes_dataset(given, tmp, 300, 3)
        records = Dataset(root).instructions()
        store = FeatureStore(root, cache_dir=tmp / "cache", progress=False)
        enc = store.text_encoder()
        enc.encode([records[0]["text"]])  # first call pays one-off allocations; time neither
        distinct = len({r["text"] for r in records})
        print(f"\n{len(records)} instructions, {distinct} distinct texts, "
              f"{torch.get_num_threads()} threads")
        t = time.perf_counter()
        old = file_order(enc, records)
        t_old = time.perf_counter() - t
        t = time.perf_counter()
        new = store._build_text()
        t_new = time.perf_counter() - t
        diff = max(float(np.abs(old[k].astype(np.float32) - new[k].astype(np.float32)).max())
                   for k in old)
        print(f"  baseline (file order, every instruction): {t_old:7.1f} s "
              f"({len(records) / t_old:5.0f} instructions/s)")
        print(f"  cache build (distinct, like lengths)    : {t_new:7.1f} s "
              f"({len(records) / t_new:5.0f} instructions/s)")
        print(f"  speed-up {t_old / t_new:.2f} x; largest difference in a value {diff:.5f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
