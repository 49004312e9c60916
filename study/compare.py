"""Human versus model on the same items: the paper's Table I row and the tests it lacked.

Subjects and runs are the units of the paper's Welch test; items are the units of the paired
tests (McNemar, bootstrap, TOST), which use the fact that both sides answered the same items."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from . import stats
from .inputs import StudyInputs


@dataclass(frozen=True)
class CompareConfig:
    alpha: float = 0.05  # the paper's and the field's convention
    margin: float = 0.05  # TOST: 5 points of accuracy is the smallest gap worth a claim here
    power: float = 0.8  # for the minimum detectable difference, Cohen's convention
    bootstrap_resamples: int = 9999  # BCa needs many; 10k keeps the CI stable to ~0.002
    seed: int = 0  # the bootstrap's resampling


def per_item(inputs: StudyInputs) -> pd.DataFrame:
    """One row per study item: share of subjects right, share of runs right, and majorities
    (True / False, or NA for a tie, which the majority McNemar leaves out)."""
    h = inputs.trials.groupby("instruction_id")["correct"].agg(human_n="size", human_k="sum")
    m = inputs.predictions.groupby("instruction_id")["correct"].agg(model_n="size", model_k="sum")
    df = h.join(m, how="inner").reset_index()
    df["human_acc"] = df["human_k"] / df["human_n"]
    df["model_acc"] = df["model_k"] / df["model_n"]
    for side in ("human", "model"):
        acc = df[f"{side}_acc"]
        df[f"{side}_majority"] = pd.array(np.where(acc == 0.5, pd.NA, acc > 0.5), dtype="boolean")
    meta = inputs.items.set_index("instruction_id")[["scene_id", "target_id", "tags", "layout"]]
    return df.join(meta, on="instruction_id")


def table_row(inputs: StudyInputs) -> pd.DataFrame:
    """The paper's Table I row: mean ± sd of per-subject and per-run accuracy, in percent."""
    rows = []
    for agent, df, by in (("human", inputs.trials, "participant"),
                          ("model", inputs.predictions, "run")):
        acc = stats.accuracy(df, by)
        ms = stats.mean_sd(acc["accuracy"] * 100)
        rows.append({"agent": agent, "units": by, **ms, "items": int(df["instruction_id"].nunique())})
    return pd.DataFrame(rows)


def mcnemar_tables(inputs: StudyInputs, items: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Each run against the human majority, and every subject–run pair on their shared items
    (Holm-adjusted, since there are many pairs)."""
    from statsmodels.stats.multitest import multipletests
    preds = inputs.predictions.pivot(index="instruction_id", columns="run", values="correct")
    maj = items.set_index("instruction_id")["human_majority"]
    decided = maj.dropna().astype(bool)
    rows = []
    for run in preds.columns:
        r = stats.mcnemar(decided, preds.loc[decided.index, run])
        rows.append({"run": run, **r, "ties_left_out": int(maj.isna().sum())})
    vs_majority = pd.DataFrame(rows)
    subj = inputs.trials.pivot(index="instruction_id", columns="participant", values="correct")
    pairs = []
    for p in subj.columns:
        answered = subj[p].dropna().astype(bool)
        for run in preds.columns:
            pairs.append({"participant": p, "run": run,
                          **stats.mcnemar(answered, preds.loc[answered.index, run])})
    pairs = pd.DataFrame(pairs)
    if len(pairs):
        pairs["p_holm"] = multipletests(pairs["p"], method="holm")[1]
    return vs_majority, pairs


def side_by_side(inputs: StudyInputs, column: str) -> pd.DataFrame:
    """Accuracy per value of an item column (``tags`` is exploded) for humans and the model."""
    meta = inputs.items.set_index("instruction_id")[[column]]
    parts = []
    for agent, df in (("human", inputs.trials), ("model", inputs.predictions)):
        d = df[["instruction_id", "correct"]].join(meta, on="instruction_id")
        if column == "tags":
            d = d.explode("tags").dropna(subset=["tags"])
        a = stats.accuracy(d, column).set_index(column)
        parts.append(a.add_prefix(f"{agent}_"))
    return parts[0].join(parts[1], how="outer").reset_index()


def compare(inputs: StudyInputs, cfg: CompareConfig = CompareConfig()) -> dict:
    """Every comparison the report shows, as DataFrames and dicts."""
    items = per_item(inputs)
    row = table_row(inputs).set_index("agent")
    h, m = row.loc["human"], row.loc["model"]
    welch = stats.welch(h["mean"], h["sd"], int(h["n"]), m["mean"], m["sd"], int(m["n"]))
    diffs = (items["human_acc"] - items["model_acc"]).to_numpy()
    vs_majority, pairs = mcnemar_tables(inputs, items)
    return {
        "items": items,
        "per_subject": stats.accuracy(inputs.trials, "participant", alpha=cfg.alpha),
        "per_run": stats.accuracy(inputs.predictions, "run", alpha=cfg.alpha),
        "table": row.reset_index(),
        "welch": welch,
        "mdd_welch": stats.mdd_welch(h["sd"], int(h["n"]), m["sd"], int(m["n"]), cfg.alpha,
                                     cfg.power),
        "mcnemar_majority": vs_majority,
        "mcnemar_pairs": pairs,
        "bootstrap": stats.bootstrap_diff(items["human_acc"], items["model_acc"], cfg.seed,
                                          cfg.bootstrap_resamples, cfg.alpha),
        "tost": stats.tost_paired(items["human_acc"], items["model_acc"], cfg.margin, cfg.alpha),
        "mdd_paired": stats.mdd_paired(diffs, cfg.alpha, cfg.power),
        "agreement": stats.agreement(inputs.trials, "instruction_id", "participant", "correct"),
        "by_tag": side_by_side(inputs, "tags"),
        "by_layout": side_by_side(inputs, "layout"),
        "config": cfg,
    }


def _pct(x: float) -> str:
    return "n/a" if x is None or np.isnan(x) else f"{100 * x:.1f} points"


def conclusion(res: dict) -> list[str]:
    """Sentences whose strength follows the tests: a difference is claimed only when detected,
    equality only when TOST shows it, and otherwise the report says what it could have seen."""
    cfg, b, tost = res["config"], res["bootstrap"], res["tost"]
    diff = b["diff"]
    maj = res["mcnemar_majority"]
    p_maj = float(maj["p"].min()) if len(maj) else np.nan
    ci = f"95% CI {_pct(b['ci_low'])} to {_pct(b['ci_high'])}"
    lines = []
    detected = b["ci_low"] > 0 or b["ci_high"] < 0
    if detected:
        who = "Humans were" if diff > 0 else "The model was"
        lines.append(f"{who} more accurate on the same items: difference {_pct(abs(diff))} "
                     f"({ci}, paired item bootstrap).")
    elif tost["equivalent"]:
        lines.append(f"Humans and the model are equivalent within ±{_pct(cfg.margin)} "
                     f"(TOST p = {tost['p']:.3g}; difference {_pct(diff)}, {ci}).")
    else:
        lines.append(f"No difference detected (difference {_pct(diff)}, {ci}; "
                     f"MDD = {_pct(res['mdd_paired'])} at {cfg.power:.0%} power). This is not "
                     f"evidence that they are equal: TOST within ±{_pct(cfg.margin)} gives "
                     f"p = {tost['p']:.3g}.")
    w = res["welch"].iloc[0]
    if np.isnan(w["p"]):
        lines.append(f"The paper's Welch test cannot be computed here ({w['note']}).")
    else:
        verdict = "a difference" if w["p"] < cfg.alpha else "no difference detected"
        lines.append(f"The paper's Welch test on subjects vs runs: t = {w['t']:.3f}, "
                     f"df = {w['df']:.1f}, p = {w['p']:.3g}: {verdict} "
                     f"(MDD = {res['mdd_welch']:.1f} points of mean accuracy).")
    if len(maj) and not np.isnan(p_maj):
        lines.append(f"McNemar against the human majority, smallest p over runs = {p_maj:.3g}"
                     f"{' (significant)' if p_maj < cfg.alpha else ''}.")
    return lines
