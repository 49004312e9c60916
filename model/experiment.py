"""The paper's protocol: seeds x variants (Table I / III) and a delta_c sweep (Table II), each run
trained on the train split, chosen on val and scored on test; tables as Markdown and CSV.

The random baseline is the exact expected top-1 of a uniform pick: the mean of 1 / candidates.
"""
from __future__ import annotations

import csv
import statistics
from pathlib import Path

from .config import TrainConfig, preset
from .train import evaluate, load_checkpoint, load_sets, train

PAPER_ORDER = ("mtcm", "lab", "lab+tab", "full")


def run_protocol(roots: list[str], out: str | Path, variants=PAPER_ORDER, seeds=(0, 1, 2, 3, 4),
                 delta_cs=(50,), epochs: int = 30, preset_name: str = "cpu", split: str = "test",
                 progress: bool = True) -> list[dict]:
    out = Path(out)
    rows = []
    combos = [(v, s, 50 if 50 in delta_cs else delta_cs[0]) for v in variants for s in seeds]
    combos += [("full", s, dc) for dc in delta_cs for s in seeds if ("full", s, dc) not in combos]
    feature_sets = {}
    for variant, seed, dc in combos:
        if dc not in feature_sets:
            feature_sets[dc] = load_sets(roots, dc, progress)
        sets = feature_sets[dc]
        name = f"{variant}-dc{dc}-s{seed}"
        run_dir = out / "runs" / name
        tcfg = TrainConfig(epochs=epochs, seed=seed, delta_c=dc)
        train(roots, preset(preset_name, variant=variant), tcfg, run_dir, progress=False,
              resume=True, sets=sets)
        model, _, _, _ = load_checkpoint(run_dir / "best.pt")
        test = [s for fs in sets for s in fs.samples(split)]
        res = evaluate(model, test, sets)
        rows.append({"variant": variant, "seed": seed, "delta_c": dc, "n": res["n"],
                     "top1": res["top1"], "source": res["source"]})
        if progress:
            print(f"{name}: test top-1 {res['top1']:.4f}")
    sets = next(iter(feature_sets.values()))
    test = [s for fs in sets for s in fs.samples(split)]
    chance = statistics.mean(1 / len(s.scene["objects"]) for s in test) if test else float("nan")
    write_tables(rows, chance, out)
    return rows


def _mean_sd(xs: list[float]) -> str:
    if len(xs) == 1:
        return f"{100 * xs[0]:.1f}"
    return f"{100 * statistics.mean(xs):.1f} ± {100 * statistics.stdev(xs):.2f}"


def write_tables(rows: list[dict], chance: float, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    dc_main = 50 if any(r["delta_c"] == 50 for r in rows) else rows[0]["delta_c"]
    by_variant = {v: [r["top1"] for r in rows if r["variant"] == v and r["delta_c"] == dc_main]
                  for v in PAPER_ORDER}
    names = {"mtcm": "MTCM (no attention branches)", "lab": "LAB only", "lab+tab": "LAB + TAB",
             "full": "MTCM-AB (LAB + TAB + nCAB)"}
    lines = ["# Table I: top-1 target accuracy (%), mean ± sd over seeds", "",
             "| method | top-1 |", "|---|---|", f"| random choice | {100 * chance:.1f} |"]
    lines += [f"| {names[v]} | {_mean_sd(xs)} |" for v, xs in by_variant.items() if xs]
    sweep = sorted({r["delta_c"] for r in rows if r["variant"] == "full"})
    lines += ["", "# Table II: delta_c sweep (MTCM-AB)", "", "| delta_c (px) | top-1 |", "|---|---|"]
    lines += [f"| {dc} | {_mean_sd([r['top1'] for r in rows if r['variant'] == 'full' and r['delta_c'] == dc])} |"
              for dc in sweep]
    lines += ["", "# Table III: ablation", "", "| LAB | TAB | nCAB | top-1 |", "|---|---|---|---|"]
    branches = {"mtcm": (0, 0, 0), "lab": (1, 0, 0), "lab+tab": (1, 1, 0), "full": (1, 1, 1)}
    for v, xs in by_variant.items():
        if xs:
            ticks = " | ".join("✓" if on else "" for on in branches[v])
            lines.append(f"| {ticks} | {_mean_sd(xs)} |")
    (out / "tables.md").write_text("\n".join(lines) + "\n")
