"""``scenegen inspect``: what a dataset holds, as counts a person can read at a glance."""
from __future__ import annotations

from collections import Counter

from .dataset import Dataset


def summarise(ds: Dataset) -> dict:
    from .language.stats import corpus_stats

    scenes = ds.scenes()
    objs = [o for s in scenes for o in s["objects"]]
    names = {(s["scene_id"], src["source_id"]): src["name"] for s in scenes for src in s["sources"]}
    per_image = [len(s["objects"]) for s in scenes]
    return {
        "scenes": len(scenes),
        "layouts": dict(Counter(s["layout"] for s in scenes).most_common()),
        "splits": dict(Counter(s["split"] for s in scenes).most_common()),
        "objects": len(objs),
        "occluded": sum(len(s.get("occluded", [])) for s in scenes),
        "candidates_per_image": _stats(per_image),
        "candidates_histogram": dict(sorted(Counter(per_image).items())),
        "categories": dict(Counter(o["category"] for o in objs).most_common()),
        "colors": dict(Counter(o["color"] for o in objs).most_common()),
        "sizes": dict(Counter(o["size"] for o in objs).most_common()),
        "sources": dict(Counter(names[(s["scene_id"], o["source_id"])]
                                for s in scenes for o in s["objects"]).most_common()),
        "visible_fraction": _stats([o["visible_fraction"] for o in objs]),
        "instructions": corpus_stats(ds.instructions()),
    }


def _stats(xs) -> dict:
    if not xs:
        return {"mean": 0.0, "min": 0, "max": 0}
    return {"mean": round(sum(xs) / len(xs), 3), "min": min(xs), "max": max(xs)}


def render_text(summary: dict) -> str:
    lines = [f"scenes      {summary['scenes']}   layouts {_inline(summary['layouts'])}   "
             f"splits {_inline(summary['splits'])}",
             f"candidates  {summary['objects']}   ({summary['occluded']} more hidden below the "
             f"visibility threshold)",
             f"per image   mean {summary['candidates_per_image']['mean']}  min "
             f"{summary['candidates_per_image']['min']}  max "
             f"{summary['candidates_per_image']['max']}",
             f"visible     mean fraction {summary['visible_fraction']['mean']}"]
    for key in ("categories", "colors", "sizes", "sources"):
        lines.append("")
        lines.append(f"{key}:")
        total = sum(summary[key].values()) or 1
        width = max((len(k) for k in summary[key]), default=0)
        for k, v in summary[key].items():
            bar = "#" * max(1, round(40 * v / total)) if v else ""
            lines.append(f"  {k:<{width}}  {v:>6}  {bar}")
    lines.append("")
    lines.append("candidates per image: " + _inline(summary["candidates_histogram"]))
    ins = summary["instructions"]
    if ins["instructions"]:
        lines += ["", f"instructions {ins['instructions']}   origins {_inline(ins['origins'])}",
                  f"  mean length {ins['mean_words']} words   vocabulary {ins['vocabulary']}   "
                  f"distinct-1 {ins['distinct_1']}  distinct-2 {ins['distinct_2']}  "
                  f"distinct-3 {ins['distinct_3']}",
                  f"  unique (resolve to their target alone) {ins['unique_share']:.1%}   "
                  f"distinct texts {ins['distinct_texts']:.1%}", "  tags (share of instructions):"]
        width = max([17, *map(len, ins["tags"])])  # v2's in_surface_position is longer
        for tag, share in ins["tags"].items():
            lines.append(f"    {tag:<{width}} {share:6.1%}  {'#' * max(1, round(40 * share))}")
    return "\n".join(lines)


def _inline(d: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in d.items())
