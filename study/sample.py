"""The items of a human study: a seeded sample stratified by layout and instruction tag.

Tags are multi-label, so each instruction is put in one stratum by its *rarest* tag in the pool
(an instruction with ``negation`` and ``color`` counts as a negation item).  Allocation is
proportional (largest remainder) with one item per stratum first when n allows, so rare tags are
not sampled away.  The file it writes is what ``annotate study DATASET --items FILE`` opens."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

from scenegen.dataset import Dataset, write_json_atomic

from .inputs import StudyInputError, items_frame
from .samplefile import FORMAT



def principal_tag(tags: tuple, freq: Counter) -> str:
    return min(tags, key=lambda t: (freq[t], t)) if tags else "untagged"


def allocate(sizes: dict, n: int) -> dict:
    """Largest-remainder proportional allocation; then, when n >= strata, each empty stratum
    takes one item from the currently largest allocation, so no stratum is left out."""
    keys = sorted(sizes)
    total = sum(sizes.values())
    quota = {k: n * sizes[k] / total for k in keys}
    alloc = {k: int(np.floor(quota[k])) for k in keys}
    left = n - sum(alloc.values())
    for k in sorted(keys, key=lambda k: (-(quota[k] - np.floor(quota[k])), k))[:left]:
        alloc[k] += 1
    if n >= len(keys):
        for k in keys:
            if alloc[k] == 0 and sizes[k] > 0:
                donor = max(keys, key=lambda d: (alloc[d], d))
                alloc[donor] -= 1
                alloc[k] = 1
    return alloc


def draw(items: pd.DataFrame, n: int, seed: int, n_practice: int = 5) -> dict:
    """Choose n items and n_practice practice items (clear ones, outside the sample)."""
    if n < 1:
        raise StudyInputError(f"--n must be at least 1, got {n}")
    if n_practice < 0:
        raise StudyInputError(f"--practice must not be negative, got {n_practice}")
    if len(items) < n + n_practice:
        raise StudyInputError(f"the pool has {len(items)} instructions; cannot draw {n} items plus "
                              f"{n_practice} practice")
    rng = np.random.default_rng([seed, 0x5A3])
    freq = Counter(t for tags in items["tags"] for t in tags)
    items = items.assign(stratum=[f"{lay}/{principal_tag(tags, freq)}"
                                  for lay, tags in zip(items["layout"], items["tags"])])
    groups = {k: sorted(g["instruction_id"]) for k, g in items.groupby("stratum")}
    alloc = allocate({k: len(v) for k, v in groups.items()}, n)
    chosen = []
    for k in sorted(groups):
        ids = groups[k]
        chosen += [ids[i] for i in sorted(rng.choice(len(ids), alloc[k], replace=False))]
    rest = items[~items["instruction_id"].isin(set(chosen))]
    clear = rest[rest["unique"] == True]  # noqa: E712 -- None (unknown) is not clear
    source = clear if len(clear) >= n_practice else rest
    practice = sorted(source["instruction_id"].to_numpy()[
        rng.choice(len(source), n_practice, replace=False)].tolist())
    strata = [{"stratum": k, "pool": len(groups[k]), "chosen": alloc[k]} for k in sorted(groups)]
    return {"items": sorted(chosen), "practice": practice, "strata": strata}


def coverage(items: pd.DataFrame, chosen: list[str]) -> pd.DataFrame:
    """Share of each tag and layout in the pool and in the sample."""
    s = items[items["instruction_id"].isin(set(chosen))]
    rows = []
    for kind, col in (("tag", "tags"), ("layout", "layout")):
        pool = items[col].explode() if col == "tags" else items[col]
        samp = s[col].explode() if col == "tags" else s[col]
        for v in sorted(set(pool.dropna())):
            rows.append({"kind": kind, "value": v, "pool_share": float((pool == v).sum() / len(items)),
                         "sample_share": float((samp == v).sum() / max(len(s), 1)),
                         "sample_n": int((samp == v).sum())})
    return pd.DataFrame(rows)


def sample_study(root: str | Path, n: int = 200, split: str = "test", seed: int = 0,
                 n_practice: int = 5, origin: str = "any", name: str | None = None) -> Path:
    """Write ``DATASET/studies/<name>.json`` and return its path."""
    ds = Dataset(root)
    if split not in ("train", "val", "test"):
        raise StudyInputError(f"--split must be train, val or test, got {split!r}")
    if origin not in ("template", "human", "imported", "any"):
        raise StudyInputError(f"--origin must be template, human, imported or any, got {origin!r}")
    items = items_frame(ds, ds.scene_index())
    pool = items[(items["split"] == split) & ((items["origin"] == origin) | (origin == "any"))]
    picked = draw(pool.reset_index(drop=True), n, seed, n_practice)
    name = name or f"{split}-n{n}-s{seed}"
    out = Path(root) / "studies" / f"{name}.json"
    out.parent.mkdir(exist_ok=True)
    write_json_atomic(out, {"format": FORMAT, "name": name, "split": split, "origin": origin,
                            "seed": seed, "n": n, **picked,
                            "coverage": coverage(pool, picked["items"]).to_dict("records")})
    return out
