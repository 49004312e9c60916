"""Response times of correct scored trials, with a stated outlier rule.

Rule: a trial is an outlier when its RT is under ``floor_ms`` (faster than reading the
instruction allows) or further than ``k_mad`` scaled MADs from its subject's median (Leys et al.
2013 recommend 2.5–3; scaled MAD = 1.4826 · MAD, so it estimates the sd for normal data)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats


@dataclass(frozen=True)
class RTRule:
    floor_ms: float = 200.0
    k_mad: float = 3.0

    def describe(self) -> str:
        return (f"correct scored trials only; excluded: RT < {self.floor_ms:g} ms, or more than "
                f"{self.k_mad:g} scaled MADs from the subject's median RT")


def flag_outliers(trials: pd.DataFrame, rule: RTRule = RTRule()) -> pd.DataFrame:
    """Correct trials with an ``outlier`` column."""
    t = trials[trials["correct"]].copy()
    med = t.groupby("participant")["rt_ms"].transform("median")
    mad = t.groupby("participant")["rt_ms"].transform(
        lambda x: stats.median_abs_deviation(x, scale="normal"))
    far = (mad > 0) & ((t["rt_ms"] - med).abs() > rule.k_mad * mad)
    t["outlier"] = (t["rt_ms"] < rule.floor_ms) | far
    return t


def summary(trials: pd.DataFrame, rule: RTRule = RTRule()) -> pd.DataFrame:
    """Per subject and overall: kept / excluded counts, median, IQR and mean RT in ms."""
    t = flag_outliers(trials, rule)
    rows = []
    for who, g in [*t.groupby("participant"), ("all", t)]:
        kept = g.loc[~g["outlier"], "rt_ms"].to_numpy()
        rows.append({"participant": who, "kept": int(kept.size), "excluded": int(g["outlier"].sum()),
                     "median_ms": float(np.median(kept)) if kept.size else np.nan,
                     "q1_ms": float(np.percentile(kept, 25)) if kept.size else np.nan,
                     "q3_ms": float(np.percentile(kept, 75)) if kept.size else np.nan,
                     "mean_ms": float(kept.mean()) if kept.size else np.nan})
    return pd.DataFrame(rows)
