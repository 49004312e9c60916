"""Templated-instruction generation for 300 scenes x 3 instructions per target, against the I/O
floor (reading the scenes and writing the same records without generating them), both measured
in this run.

    python benchmarks/bench_instruct.py [--dataset DIR]   # default: makes 300 mixed scenes first
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

from scenegen.config import GenConfig, RunOptions
from scenegen.dataset import Dataset
from scenegen.generate import generate
from scenegen.language import InstructConfig, instruct_dataset


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", help="an existing dataset to use (it gets instructions.jsonl)")
    args = ap.parse_args()
    tmp = None
    if args.dataset:
        root = Path(args.dataset)
    else:
        tmp = Path(tempfile.mkdtemp(prefix="bench-instruct-"))
        root = tmp / "d"
        print("making 300 mixed scenes (small images; text needs no pixels) ...", flush=True)
        generate(GenConfig(scenes=300, layout="mixed", width=96, height=72),
                 RunOptions(out=str(root)), progress=False)
    try:
        t = time.perf_counter()
        result = instruct_dataset(root, InstructConfig(per_target=3), progress=False)
        total = time.perf_counter() - t
        ds = Dataset(root)
        records = ds.instructions()
        t = time.perf_counter()
        ds.scenes()
        ds.manifest
        ds.write_instructions(records)
        floor = time.perf_counter() - t
        n = result["templated"]
        scenes = len(ds.scenes())
        print(f"\n{scenes} scenes, {n} instructions ({n / scenes:.1f} a scene), "
              f"{result['unique'] / n:.1%} unique")
        print(f"{'run':<52}{'seconds':>9}{'instr/s':>10}")
        print(f"{'I/O floor: read scenes, validate + write the records':<52}{floor:>9.2f}"
              f"{n / floor:>10.0f}")
        print(f"{'scenegen instruct --per-target 3':<52}{total:>9.2f}{n / total:>10.0f}"
              f"  ({total / floor:.1f} x floor)")
        ok = total < 30
        print(f"\ntarget: [{'ok' if ok else 'MISSED'}] seconds, not minutes: {total:.1f} s")
        return 0 if ok else 1
    finally:
        if tmp:
            shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
