"""``study report``: every comparison as Markdown, a standalone HTML page, CSV tables and PNGs.

The HTML embeds its figures (base64), so the one file can be mailed to a reviewer; the Markdown
links to the same PNGs beside it."""
from __future__ import annotations

import base64
import html
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from scenegen.dataset import atomic_write_bytes

from . import plots, rt
from .compare import CompareConfig, compare, conclusion
from .errors import error_table
from .gallery import write_gallery
from .inputs import load


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "–" if np.isnan(v) else f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}"
    if isinstance(v, (tuple, list)):
        return ", ".join(map(str, v))
    return "–" if v is None or v is pd.NA else str(v)


def _pcts(df: pd.DataFrame) -> pd.DataFrame:
    """Accuracy and CI columns shown in percent."""
    df = df.copy()
    for c in df.columns:
        if c.endswith(("accuracy", "ci_low", "ci_high", "share")):
            df[c] = df[c].astype(float) * 100
    return df


class Doc:
    """Builds the Markdown and the HTML side by side, section by section."""

    def __init__(self, title: str):
        self.md = [f"# {title}", ""]
        self.html = [f"<h1>{html.escape(title)}</h1>"]

    def h(self, text: str):
        self.md += [f"## {text}", ""]
        self.html.append(f"<h2>{html.escape(text)}</h2>")

    def p(self, text: str):
        self.md += [text, ""]
        self.html.append(f"<p>{html.escape(text)}</p>")

    def table(self, df: pd.DataFrame):
        cols = list(df.columns)
        rows = [[_fmt(v) for v in r] for r in df.itertuples(index=False)]
        self.md += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        self.md += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
        self.md.append("")
        head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                       for r in rows)
        self.html.append(f"<table><tr>{head}</tr>{body}</table>")

    def image(self, path: Path, rel: str, caption: str):
        self.md += [f"![{caption}]({rel})", ""]
        data = base64.b64encode(path.read_bytes()).decode()
        self.html.append(f'<figure><img src="data:image/png;base64,{data}" alt="'
                         f'{html.escape(caption)}"><figcaption>{html.escape(caption)}'
                         f"</figcaption></figure>")

    def write(self, out: Path):
        atomic_write_bytes(out / "report.md", "\n".join(self.md).encode())
        page = ("<!doctype html><html><head><meta charset='utf-8'><title>fetchlab study report"
                "</title><style>body{font-family:sans-serif;max-width:1000px;margin:2em auto}"
                "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
                "padding:2px 6px;font-size:13px}img{max-width:100%}</style></head><body>"
                + "\n".join(self.html) + "</body></html>")
        atomic_write_bytes(out / "report.html", page.encode())


def build_report(root: str | Path, out: str | Path | None = None, runs: list[str] | None = None,
                 cfg: CompareConfig = CompareConfig(), rt_rule: rt.RTRule = rt.RTRule(),
                 gallery_limit: int = 24, study_id: int | None = None) -> dict:
    root = Path(root)
    out = Path(out) if out else root / "report"
    (out / "figures").mkdir(parents=True, exist_ok=True)
    inputs = load(root, runs, study_id)
    res = compare(inputs, cfg)
    doc = Doc(f"Human vs model: {root.name}")
    doc.h("Conclusion")
    for line in conclusion(res):
        doc.p(line)
    n_items = len(res["items"])
    doc.p(f"{n_items} items; {inputs.trials['participant'].nunique()} subjects "
          f"({len(inputs.trials)} scored trials, {inputs.practice_trials} practice trials left "
          f"out); {inputs.predictions['run'].nunique()} model runs "
          f"({inputs.dropped_predictions} predictions on items no subject saw left out).")

    doc.h("Table I row (mean ± sd, %)")
    t = res["table"].set_index("agent")
    doc.table(pd.DataFrame([{"dataset": root.name,
                             **{f"{a} ({t.loc[a, 'units']}s, n={int(t.loc[a, 'n'])})":
                                f"{t.loc[a, 'mean']:.1f} ± {_fmt(t.loc[a, 'sd'])}"
                                for a in ("model", "human")}}]))
    doc.h("Per subject (95% Wilson CI)")
    doc.table(_pcts(res["per_subject"]))
    doc.h("Per model run (95% Wilson CI)")
    doc.table(_pcts(res["per_run"]))
    doc.image(plots.accuracy_per_agent(res["per_subject"], res["per_run"],
                                       out / "figures" / "accuracy.png"),
              "figures/accuracy.png", "Accuracy per subject and per run")

    doc.h("Tests")
    w = res["welch"].iloc[0]
    doc.p(f"Welch t-test (the paper's; subjects vs runs, scipy ttest_ind_from_stats): "
          f"t = {_fmt(w['t'])}, df = {_fmt(w['df'])}, p = {_fmt(w['p'])}. {w['note']} "
          f"Minimum detectable difference at {cfg.power:.0%} power: {_fmt(res['mdd_welch'])} points.")
    doc.p("Exact McNemar, each run vs the human majority (items with a tied majority left out):")
    doc.table(res["mcnemar_majority"])
    doc.p("Exact McNemar, every subject–run pair on the items both answered (Holm-adjusted):")
    doc.table(res["mcnemar_pairs"])
    b, tost = res["bootstrap"], res["tost"]
    doc.p(f"Paired item bootstrap ({b['method']}, {cfg.bootstrap_resamples} resamples, seed "
          f"{cfg.seed}) of human − model accuracy: {100 * b['diff']:.1f} points, 95% CI "
          f"{100 * b['ci_low']:.1f} to {100 * b['ci_high']:.1f}.")
    doc.p(f"TOST equivalence within ±{100 * cfg.margin:.0f} points (paired, statsmodels "
          f"ttost_paired): p = {_fmt(tost['p'])}; "
          f"{'equivalent' if tost['equivalent'] else 'equivalence not shown'}. {tost['note']}")
    doc.p(f"Minimum detectable difference of the paired test with {n_items} items at "
          f"{cfg.power:.0%} power, α = {cfg.alpha}: "
          f"{_fmt(100 * res['mdd_paired'])} points.")

    doc.h("Agreement between subjects (correct / incorrect)")
    ag = res["agreement"]
    doc.p(f"{ag['raters']} subjects on the {ag['items']} items all of them answered: raw "
          f"agreement {_fmt(ag['raw'])}, Fleiss' kappa {_fmt(ag['kappa'])}. {ag['note']}")

    doc.h("By instruction tag")
    doc.table(_pcts(res["by_tag"]))
    doc.image(plots.per_tag(res["by_tag"], out / "figures" / "tags.png"), "figures/tags.png",
              "Accuracy by tag, humans and model")
    doc.h("By layout")
    doc.table(_pcts(res["by_layout"]))

    tagged = inputs.items.set_index("instruction_id").loc[res["items"]["instruction_id"], "tags"]
    errors = {}
    if tagged.map(len).sum():
        doc.h("Error categories (in the style of the paper's Table IV)")
        doc.p("Each wrong answer gets its first matching cause; the rules are in study/errors.py.")
        errors = {"human": error_table(inputs.trials, inputs.items, inputs.scenes,
                                       "chosen_target_id"),
                  "model": error_table(inputs.predictions, inputs.items, inputs.scenes,
                                       "predicted_target_id")}
        both = errors["human"].merge(errors["model"], on=["id", "description"],
                                     suffixes=("_human", "_model"))
        doc.table(_pcts(both))

    doc.h("Response times")
    doc.p(f"Rule: {rt_rule.describe()}.")
    rts = rt.summary(inputs.trials, rt_rule)
    doc.table(rts)
    doc.image(plots.rt_distribution(rt.flag_outliers(inputs.trials, rt_rule),
                                    out / "figures" / "rt.png"), "figures/rt.png",
              "Response times of correct trials")

    doc.h("Where humans and the model disagree")
    gallery = write_gallery(inputs, res["items"], out / "gallery", gallery_limit)
    if not gallery:
        doc.p("No item where the human majority and the model majority differ in correctness.")
    for g in gallery:
        doc.image(g["path"], f"gallery/{g['path'].name}",
                  f"{g['instruction_id']}: \"{g['text']}\" (humans {100 * g['human_acc']:.0f}% "
                  f"right, model {100 * g['model_acc']:.0f}%)")
    doc.h("Settings")
    doc.p(json.dumps({"compare": asdict(cfg), "rt": asdict(rt_rule),
                      "runs": sorted(inputs.predictions["run"].unique())}))
    doc.write(out)
    for name in ("per_subject", "per_run", "mcnemar_majority", "mcnemar_pairs", "by_tag",
                 "by_layout", "items", "table"):
        res[name].to_csv(out / f"{name}.csv", index=False)
    rts.to_csv(out / "rt.csv", index=False)
    for side, df in errors.items():
        df.to_csv(out / f"errors_{side}.csv", index=False)
    return {**res, "out": out, "gallery": gallery, "errors": errors, "rt": rts}
