"""The model's targets on people's language, over seeds, beside a baseline recipe's runs.

Scores trained runs with `mtcm eval --json` (the public command, so the figures are what a user
gets) on the free-form dev part and on a templated dataset's test split, and prints one table:
mean ± sd over the runs of each recipe, the targets of the model's issue, and whether each
holds.  It trains nothing: the commands that made the runs are in docs/benchmarks.md.

    python benchmarks/freeform/targets.py --recipe "v2 + free-form train" runs/v2-s0 runs/v2-s1 \\
        --baseline "templates v1" runs/v1-s0 --dev data/freeform-dev --test data/tmpl600-v2

The exit status is 1 when a target is missed, 0 when all hold.
"""
from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
from pathlib import Path

# (column, what it means, target test): the targets, stated where they are checked.
TARGETS = {"dev_human": ("people's instructions, dev part", lambda m, b: m >= 0.88, ">= 88 %"),
           "gap": ("templated - people's, same dev targets", lambda m, b: m <= 0.04,
                   "<= 4 points"),
           "test_template": ("templated test split", lambda m, b: m >= 0.90, ">= 90 %"),
           "test_source": ("source, templated test split",
                           lambda m, b: b is None or m >= b, "no regression on the baseline")}
COLUMNS = ("dev_human", "dev_template", "gap", "dev_human_source", "test_template",
           "test_source")


def mtcm() -> str:
    exe = Path(sys.executable).with_name("mtcm")
    return str(exe) if exe.exists() else "mtcm"


def evaluate(checkpoint: Path, dataset: str, split: str) -> dict:
    out = subprocess.run([mtcm(), "eval", str(checkpoint), dataset, "--split", split, "--json",
                          "--quiet"], capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"targets: error: mtcm eval {checkpoint} {dataset}: "
                         f"{out.stderr.strip().splitlines()[-1:]}")
    return json.loads(out.stdout)


def score(run: Path, dev: str, test: str) -> dict:
    checkpoint = run / "best.pt" if run.is_dir() else run
    d, t = evaluate(checkpoint, dev, "all"), evaluate(checkpoint, test, "test")
    same = d["same_targets"]
    return {"run": str(run), "dev_human": same["human"], "dev_template": same["template"],
            "gap": same["gap"], "dev_human_source": d["by_origin"]["human"]["source"],
            "test_template": t["top1"], "test_source": t["source"]}


def summary(rows: list[dict]) -> dict:
    out = {}
    for c in COLUMNS:
        vals = [r[c] for r in rows]
        out[c] = (statistics.mean(vals), statistics.stdev(vals) if len(vals) > 1 else 0.0)
    return out


def fmt(mean_sd: tuple[float, float], n: int) -> str:
    m, sd = mean_sd
    return f"{100 * m:.1f} ± {100 * sd:.1f}" if n > 1 else f"{100 * m:.1f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    ap.add_argument("runs", nargs="+", type=Path, help="run folders (their best.pt) of the recipe")
    ap.add_argument("--recipe", default="recipe", help="the recipe's name in the table "
                    "(default recipe)")
    ap.add_argument("--baseline", nargs="+", default=None, metavar="NAME_OR_RUN",
                    help="a name, then run folders of the baseline recipe (default: none; the "
                         "source target then goes unchecked)")
    ap.add_argument("--dev", default="data/freeform-dev", help="the free-form dev dataset, with "
                    "templated instructions for the same targets (default data/freeform-dev)")
    ap.add_argument("--test", required=True, help="the templated dataset whose test split is "
                    "scored (required)")
    ap.add_argument("--csv", type=Path, default=None, help="also write every run's row here "
                    "(default: none)")
    args = ap.parse_args(argv)
    recipes = [(args.recipe, args.runs)]
    if args.baseline:
        if len(args.baseline) < 2:
            ap.error("--baseline needs a name and at least one run folder")
        recipes.insert(0, (args.baseline[0], [Path(p) for p in args.baseline[1:]]))
    for _, runs in recipes:
        for r in runs:
            if not (r / "best.pt" if r.is_dir() else r).is_file():
                ap.error(f"{r}: no best.pt there")
    rows, table = [], {}
    for name, runs in recipes:
        scored = [{"recipe": name, **score(r, args.dev, args.test)} for r in runs]
        rows += scored
        table[name] = (summary(scored), len(scored))
    print(f"| recipe | runs | {' | '.join(COLUMNS)} |")
    print(f"|---|---|{'---|' * len(COLUMNS)}")
    for name, (s, n) in table.items():
        print(f"| {name} | {n} | " + " | ".join(fmt(s[c], n) for c in COLUMNS) + " |")
    ours, _ = table[args.recipe]
    base = table[args.baseline[0]][0] if args.baseline else None
    missed = 0
    print()
    for col, (what, holds, target) in TARGETS.items():
        b = base[col][0] if base else None
        ok = holds(ours[col][0], b)
        missed += not ok
        unit = " points" if col == "gap" else " %"  # the gap is a difference of two shares
        vs = f" (baseline {100 * b:.1f}{unit})" if b is not None else ""
        print(f"target [{'ok' if ok else 'MISSED'}] {what}: {100 * ours[col][0]:.1f}{unit}, "
              f"{target}{vs}")
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with args.csv.open("w", newline="") as f:
            w = csv.DictWriter(f, ["recipe", "run", *COLUMNS])
            w.writeheader()
            w.writerows(rows)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
