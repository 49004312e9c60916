"""What one dataset's features hold in memory once training can read them: each object kind
kept once, stacked (``model.data.Rows``, now), against the loaded per-key arrays kept beside
their stacked tables (the baseline, as ``FeatureSet`` did before), each measured in a fresh
process of this run.  Only reads caches already built; a missing cache is named, not built.

    python benchmarks/feature_memory.py DATASET [--delta-c 50] [--vision-weights FILE]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, sys, numpy as np, torch
from model.data import OBJECT_KINDS, FeatureSet
from model.features import FeatureStore
from model.memory import release_memory

def rss():
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmRSS")) / 2**20

root, delta_c, weights, how = sys.argv[1], int(sys.argv[2]), sys.argv[3] or None, sys.argv[4]
store = FeatureStore(root, delta_c, progress=False, vision_weights=weights)
missing = [k for k, key in store.keys().items()
           if not (store.cache_dir / f"{k}-{key}.pt").exists()]
if missing:
    sys.exit(f"no cache for {', '.join(missing)} in {store.cache_dir} (train once to build it)")
before = rss()
if how == "baseline":
    feats = store.load()  # kept alive with the tables, as FeatureSet held both
    tables = {k: torch.from_numpy(np.stack([np.asarray(v) for v in feats[k].values()]))
              for k in OBJECT_KINDS}
    release_memory()
else:
    fs = FeatureSet(store)
print(json.dumps({"gb": rss() - before}))
"""


def measure(args, how: str) -> float:
    out = subprocess.run([sys.executable, "-c", CHILD, args.dataset, str(args.delta_c),
                          args.vision_weights or "", how],
                         capture_output=True, text=True)
    if out.returncode:
        sys.exit(f"feature_memory: {how}: {out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])["gb"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dataset")
    p.add_argument("--delta-c", type=int, default=50)
    p.add_argument("--vision-weights")
    args = p.parse_args()
    base, now = measure(args, "baseline"), measure(args, "now")
    print(f"| features of {args.dataset} (δc {args.delta_c}) | resident GB |\n|---|---|\n"
          f"| per-key arrays beside the stacked tables (baseline) | {base:.2f} |\n"
          f"| each object kind once, stacked (now) | {now:.2f} |\n"
          f"| saved | {base - now:.2f} ({100 * (base - now) / base:.0f} %) |")


if __name__ == "__main__":
    main()
