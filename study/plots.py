"""The report's figures: accuracy with CIs per agent, per-tag comparison, RT distribution."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display on a server
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

HUMAN, MODEL = "#1f77b4", "#d62728"


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _err(acc: pd.DataFrame, prefix: str = "") -> np.ndarray:
    a = acc[f"{prefix}accuracy"].to_numpy(dtype=float)
    return np.vstack([a - acc[f"{prefix}ci_low"].to_numpy(dtype=float),
                      acc[f"{prefix}ci_high"].to_numpy(dtype=float) - a]) * 100


def accuracy_per_agent(per_subject: pd.DataFrame, per_run: pd.DataFrame, path: Path) -> Path:
    """One point per subject and per run with its 95% Wilson CI; the two means as lines."""
    fig, ax = plt.subplots(figsize=(max(5, 0.45 * (len(per_subject) + len(per_run)) + 2), 3.6))
    labels = list(per_subject["participant"]) + list(per_run["run"])
    x = np.arange(len(labels))
    ns = len(per_subject)
    ax.errorbar(x[:ns], per_subject["accuracy"] * 100, yerr=_err(per_subject), fmt="o",
                color=HUMAN, capsize=3, label="subjects")
    ax.errorbar(x[ns:], per_run["accuracy"] * 100, yerr=_err(per_run), fmt="s", color=MODEL,
                capsize=3, label="model runs")
    for sl, acc, color in ((slice(0, ns), per_subject, HUMAN), (slice(ns, None), per_run, MODEL)):
        ax.hlines(acc["accuracy"].mean() * 100, x[sl][0] - 0.3, x[sl][-1] + 0.3, color=color,
                  linestyle="--", linewidth=1)
    ax.set_xticks(x, labels, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("top-1 accuracy (%)")
    ax.set_ylim(0, 105)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Accuracy per subject and per run (95% Wilson CI)")
    return _save(fig, path)


def per_tag(by_tag: pd.DataFrame, path: Path) -> Path:
    """Human and model accuracy per instruction tag, side by side, with CIs."""
    df = by_tag.dropna(subset=["human_accuracy", "model_accuracy"], how="all")
    fig, ax = plt.subplots(figsize=(max(5, 0.7 * len(df) + 2), 3.8))
    x = np.arange(len(df))
    for off, side, color in ((-0.2, "human", HUMAN), (0.2, "model", MODEL)):
        acc = df[f"{side}_accuracy"].to_numpy(dtype=float) * 100
        ax.bar(x + off, np.nan_to_num(acc), width=0.4, color=color, alpha=0.8, label=side,
               yerr=np.nan_to_num(_err(df, f"{side}_")), capsize=2)
    n = df["human_n"].fillna(0).astype(int)
    ax.set_xticks(x, [f"{t} (n={k})" for t, k in zip(df["tags"], n)], rotation=45, ha="right",
                  fontsize=8)
    ax.set_ylabel("top-1 accuracy (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8)
    ax.set_title("Accuracy by instruction tag (95% Wilson CI)")
    return _save(fig, path)


def rt_distribution(flagged: pd.DataFrame, path: Path) -> Path:
    """Histogram of kept RTs of correct trials, one colour per subject, outliers marked."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    kept = flagged[~flagged["outlier"]]
    if len(kept):
        bins = np.linspace(0, np.percentile(kept["rt_ms"], 99) * 1.05, 30)
        data = [g["rt_ms"].to_numpy() for _, g in kept.groupby("participant")]
        ax.hist(data, bins=bins, stacked=True, label=sorted(kept["participant"].unique()))
        if len(data) <= 12:
            ax.legend(fontsize=7, ncols=2)
    out = flagged[flagged["outlier"]]
    ax.plot(out["rt_ms"].clip(upper=ax.get_xlim()[1]), np.zeros(len(out)), "kx",
            label="excluded")
    ax.set_xlabel("response time of correct trials (ms)")
    ax.set_ylabel("trials")
    ax.set_title(f"Response times ({len(kept)} kept, {len(out)} excluded)")
    return _save(fig, path)
