"""What a run's wrong choices get wrong: for each predictions file (``mtcm predict``), the
templated instructions whose chosen object the frame does not fit (``matches``), each counted
once under the first attribute the chosen object contradicts (category, colour, excluded
colour, source, size), or as relational where it has them all and only a position or a
landmark relation rules it out.  Then the categories most often taken for the named one.

    python benchmarks/error_kinds.py DATASET PREDICTIONS.jsonl [PREDICTIONS.jsonl ...]
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scenegen.dataset import Dataset  # noqa: E402

KINDS = ("category", "color", "not_color", "source", "size", "position", "relation", "other")


def contradicted(frame: dict, chosen: dict) -> str:
    """The first attribute of the frame the chosen object lacks (KINDS' order)."""
    if frame.get("category") and chosen["category"] != frame["category"]:
        return "category"
    if frame.get("color") and chosen["color"] != frame["color"]:
        return "color"
    if frame.get("not_color") and chosen["color"] == frame["not_color"]:
        return "not_color"
    if frame.get("source") and chosen["source_id"] != frame["source"]:
        return "source"
    if frame.get("size") and chosen["size"] != frame["size"]:
        return "size"
    for kind in ("position", "relation"):
        if frame.get(kind):
            return kind
    return "other"


def breakdown(ds: Dataset, predictions: Path) -> tuple[int, Counter, Counter]:
    """(instructions, {kind: wrong}, {(named, chosen) category: wrong}) of one predictions file."""
    scenes = {s["scene_id"]: s for s in ds.scenes()}
    instructions = {i["instruction_id"]: i for i in ds.instructions()}
    kinds, pairs, n = Counter(), Counter(), 0
    for line in predictions.read_text().splitlines():
        p = json.loads(line)
        ins = instructions[p["instruction_id"]]
        if ins.get("origin") != "template":
            continue
        n += 1
        if p["predicted_target_id"] in ins["matches"]:
            continue
        objects = {o["object_id"]: o for o in scenes[p["scene_id"]]["objects"]}
        chosen, frame = objects[p["predicted_target_id"]], ins.get("frame") or {}
        kind = contradicted(frame, chosen)
        kinds[kind] += 1
        if kind == "category":
            pairs[frame["category"], chosen["category"]] += 1
    return n, kinds, pairs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("predictions", nargs="+")
    ap.add_argument("--pairs", type=int, default=10, help="how many category confusions to list")
    args = ap.parse_args(argv)
    ds = Dataset(args.dataset)
    print("| predictions | n | wrong | " + " | ".join(KINDS) + " |")
    print("|---|---|---|" + "---|" * len(KINDS))
    confusions = []
    for path in args.predictions:
        n, kinds, pairs = breakdown(ds, Path(path))
        print(f"| {Path(path).stem} | {n} | {sum(kinds.values())} | "
              + " | ".join(str(kinds[k]) for k in KINDS) + " |")
        confusions.append((Path(path).stem, pairs))
    for stem, pairs in confusions:
        print(f"\n{stem}: named -> chosen category, " + ", ".join(
            f"{a} -> {b} {c}" for (a, b), c in pairs.most_common(args.pairs)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
