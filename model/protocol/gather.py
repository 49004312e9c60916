"""One protocol's tables from the results of several: ``mtcm tables``.

A five-seed protocol on ds3000 + ds1000x6 is some fifteen hours of runs, so it is made in parts:
seeds on different machines or days, a variant added later, a run's checkpoints gone with a
machine and only its row left in a CSV.  Gathering the runs/ folders and rerunning ``mtcm
experiment`` needs every run's checkpoint; this needs only the rows.  It refuses what would make
one table of different things: rows of different test splits (their instruction counts differ),
two different rows for one (variant, delta_c, seed), folders whose baselines disagree.
"""
from __future__ import annotations

import json
from pathlib import Path

from .compare import read_results
from .experiment import BASELINES, PAPER_ORDER, write_tables


def gather(sources: list[str | Path]) -> tuple[list[dict], dict, dict]:
    """The rows of every source (an ``mtcm experiment`` folder or a results CSV), each run once,
    in (variant order of the paper, delta_c, seed) order, and the baselines of the folders that
    saved them (``chance``, ``ceiling``; empty when none did)."""
    rows: dict[tuple, tuple[dict, str]] = {}
    counts: dict[int, str] = {}
    baselines: tuple[dict, str] | None = None
    for source in sources:
        path = Path(source) if Path(source).suffix == ".csv" else Path(source) / "results.csv"
        for key, metrics in read_results(path, counts=True).items():
            n = metrics.pop("n")
            if key[0] not in PAPER_ORDER:  # a table would leave it out without a word
                raise ValueError(f"{path}: variant {key[0]!r} is not one of "
                                 f"{', '.join(PAPER_ORDER)}")
            counts.setdefault(n, f"{path} ({key[0]} dc{key[1]} s{key[2]})")
            row = {"variant": key[0], "seed": key[2], "delta_c": key[1], "n": n,
                   **metrics}
            if key in rows and rows[key][0] != row:
                raise ValueError(f"{key[0]} dc{key[1]} s{key[2]} has two different rows: in "
                                 f"{rows[key][1]} top-1 {rows[key][0]['top1']} and in {path} "
                                 f"top-1 {row['top1']}; keep one source of each run")
            rows.setdefault(key, (row, str(path)))
        if len(counts) > 1:
            (a, where_a), (b, where_b) = list(counts.items())[:2]
            raise ValueError(f"rows of different test splits: {where_a} scored {a} "
                             f"instructions, {where_b} {b}")
        saved = path.parent / BASELINES  # an experiment folder's; another CSV's folder has none
        if path.name == "results.csv" and saved.is_file():
            found = _baselines(saved)
            if baselines is not None and found != baselines[0]:
                raise ValueError(f"{saved} and {baselines[1]} hold different baselines, so "
                                 "their test splits differ")
            baselines = baselines or (found, str(saved))
    if not rows:
        raise ValueError(f"no runs in {', '.join(map(str, sources))}")
    ordered = sorted(rows, key=lambda k: (PAPER_ORDER.index(k[0]), k[1], k[2]))
    chance, ceiling = baselines[0] if baselines else ({}, {})
    return [rows[k][0] for k in ordered], chance, ceiling


def write_gathered(sources: list[str | Path], out: str | Path) -> list[dict]:
    rows, chance, ceiling = gather(sources)
    write_tables(rows, chance, ceiling, Path(out))
    return rows


def _baselines(path: Path) -> tuple[dict, dict]:
    try:
        saved = json.loads(path.read_text())
        return ({k: float(v) for k, v in saved["chance"].items()},
                {k: float(v) for k, v in saved["ceiling"].items()})
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        raise ValueError(f"{path}: not the baselines mtcm experiment writes ({e})") from e
