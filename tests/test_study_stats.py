"""The study's statistics against reference values computed independently of the code under
test, each with its source, and the degenerate inputs a small study produces."""
from __future__ import annotations

from math import comb

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from study import stats
from study.errors import categorise
from study.rt import RTRule, flag_outliers, summary
from study.sample import allocate


@pytest.mark.parametrize("k,n,low,high", [
    # Newcombe (1998), Statistics in Medicine 17:857-872, Table I, method 3 (Wilson score).
    (81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718)])
def test_wilson_matches_newcombe(k, n, low, high):
    lo, hi = stats.wilson(k, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


def test_accuracy_table_per_group():
    df = pd.DataFrame({"who": ["a"] * 263 + ["b"] * 20, "correct": [True] * 81 + [False] * 182
                       + [False] * 20})
    acc = stats.accuracy(df, "who").set_index("who")
    assert acc.loc["a", "k"] == 81 and acc.loc["a", "n"] == 263
    assert acc.loc["a", "ci_low"] == pytest.approx(0.2553, abs=5e-5)
    assert acc.loc["b", "accuracy"] == 0 and acc.loc["b", "ci_high"] == pytest.approx(0.1611, abs=5e-5)


def test_welch_reproduces_the_papers_comparison():
    # The paper: humans 90.3 ± 2.01 against MTCM-AB 90.1 ± 0.47, 5 subjects and 5 runs.
    # By hand: se = sqrt(2.01²/5 + 0.47²/5) = 0.92314, t = 0.2/se = 0.21665,
    # Welch–Satterthwaite df = 4.436, two-sided p = 0.838.
    w = stats.welch(90.3, 2.01, 5, 90.1, 0.47, 5).iloc[0]
    assert w["t"] == pytest.approx(0.2 / np.sqrt(2.01 ** 2 / 5 + 0.47 ** 2 / 5), rel=1e-9)
    assert w["t"] == pytest.approx(0.217, abs=5e-4)
    assert w["df"] == pytest.approx(4.436, abs=1e-3)
    assert w["p"] == pytest.approx(0.84, abs=0.005)


def test_welch_degenerate_inputs_say_why():
    assert "2 subjects" in stats.welch(90, np.nan, 1, 80, 1.0, 5).iloc[0]["note"]
    w = stats.welch(100, 0.0, 3, 100, 0.0, 3).iloc[0]
    assert np.isnan(w["p"]) and "zero variance" in w["note"]


def test_mcnemar_exact_binomial_by_hand():
    # 1 item only A right, 7 only B right: p = 2 · (C(8,0) + C(8,1)) / 2^8 = 0.0703125.
    a = [True] * 5 + [True] + [False] * 7 + [False] * 3
    b = [True] * 5 + [False] + [True] * 7 + [False] * 3
    r = stats.mcnemar(pd.Series(a), pd.Series(b))
    assert (r["both"], r["only_a"], r["only_b"], r["neither"]) == (5, 1, 7, 3)
    assert r["p"] == pytest.approx(2 * (comb(8, 0) + comb(8, 1)) / 2 ** 8, rel=1e-12)
    assert stats.mcnemar(pd.Series([True, False]), pd.Series([True, False]))["p"] == 1.0


def test_fleiss_kappa_matches_the_worked_example():
    # Fleiss (1971) via Wikipedia's worked example: 10 subjects, 14 raters, 5 categories,
    # mean agreement P̄ = 0.378, κ = 0.210.
    table = [[0, 0, 0, 0, 14], [0, 2, 6, 4, 2], [0, 0, 3, 5, 6], [0, 3, 9, 2, 0],
             [2, 2, 8, 1, 1], [7, 7, 0, 0, 0], [3, 2, 6, 3, 0], [2, 5, 3, 2, 2],
             [6, 5, 2, 1, 0], [0, 2, 2, 3, 7]]
    rows = [{"item": i, "rater": j, "label": int(lab)} for i, r in enumerate(table)
            for j, lab in enumerate(np.repeat(np.arange(5), r))]
    ag = stats.agreement(pd.DataFrame(rows), "item", "rater", "label")
    assert ag["kappa"] == pytest.approx(0.210, abs=5e-4)
    assert ag["raw"] == pytest.approx(0.378, abs=5e-4)


def test_agreement_degenerate():
    everyone_right = pd.DataFrame({"item": [1, 1, 2, 2], "rater": ["a", "b"] * 2,
                                   "label": [True] * 4})
    ag = stats.agreement(everyone_right, "item", "rater", "label")
    assert ag["raw"] == 1.0 and np.isnan(ag["kappa"]) and "undefined" in ag["note"]
    single = stats.agreement(everyone_right[everyone_right.rater == "a"], "item", "rater", "label")
    assert np.isnan(single["raw"]) and "2 raters" in single["note"]


def test_tost_equals_two_one_sided_t_tests():
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 1, 60)
    b = a + rng.normal(0.01, 0.05, 60)
    d = a - b
    # Independently: the larger p of H0: d <= -m and H0: d >= m, each a one-sided t-test.
    p_low = sps.ttest_1samp(d + 0.05, 0, alternative="greater").pvalue
    p_high = sps.ttest_1samp(d - 0.05, 0, alternative="less").pvalue
    r = stats.tost_paired(a, b, 0.05)
    assert r["p"] == pytest.approx(max(p_low, p_high), rel=1e-9) and r["equivalent"]
    assert not stats.tost_paired(a, b + 0.2, 0.05)["equivalent"]


def test_mdd_has_the_stated_power():
    d = np.random.default_rng(2).normal(0, 0.3, 200)
    mdd = stats.mdd_paired(d)
    # Independently: power of a two-sided paired t-test at effect mdd/sd, noncentral t.
    n, sd = d.size, d.std(ddof=1)
    crit = sps.t.ppf(0.975, n - 1)
    nc = mdd / sd * np.sqrt(n)
    power = 1 - sps.nct.cdf(crit, n - 1, nc) + sps.nct.cdf(-crit, n - 1, nc)
    assert power == pytest.approx(0.8, abs=1e-4)
    assert mdd == pytest.approx((1.959964 + 0.841621) * sd / np.sqrt(n), rel=0.01)
    assert np.isnan(stats.mdd_paired(np.zeros(10)))


def test_bootstrap_ci_near_the_t_interval_on_many_items():
    rng = np.random.default_rng(3)
    a = rng.binomial(5, 0.8, 500) / 5
    b = rng.binomial(5, 0.7, 500) / 5
    r = stats.bootstrap_diff(a, b, seed=0, n_resamples=4999)
    d = a - b
    half = sps.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / np.sqrt(d.size)
    assert r["diff"] == pytest.approx(d.mean())
    assert r["ci_low"] == pytest.approx(d.mean() - half, abs=0.006)
    assert r["ci_high"] == pytest.approx(d.mean() + half, abs=0.006)
    same = stats.bootstrap_diff(np.ones(5), np.ones(5), seed=0)
    assert same["ci_low"] == same["ci_high"] == 0 and same["method"] == "degenerate"


def test_allocation_is_proportional_and_keeps_rare_strata():
    alloc = allocate({"a": 900, "b": 90, "rare": 10}, 100)
    assert sum(alloc.values()) == 100 and alloc["rare"] >= 1
    assert alloc == {"a": 90, "b": 9, "rare": 1}  # exactly proportional
    assert allocate({"a": 995, "rare": 5}, 50) == {"a": 49, "rare": 1}  # 0.25 rounds up to one
    assert sum(allocate({"a": 3, "b": 3, "c": 3}, 2).values()) == 2


def test_error_categories_follow_the_rules():
    t = {"source_id": "tl", "color": "red", "size": "small", "category": "mug"}
    other_box = {**t, "source_id": "br"}
    assert categorise(("color",), False, other_box, t) == "ES"
    assert categorise(("negation", "color"), True, other_box, t) == "NE"
    assert categorise(("source",), True, other_box, t) == "SE"
    assert categorise(("position", "source"), True, t, t) == "RES"
    assert categorise(("landmark",), True, t, t) == "REL"
    assert categorise(("color",), True, {**t, "color": "blue"}, t) == "SU"
    assert categorise((), True, {**t, "size": "large"}, t) == "TR"
    assert categorise((), True, {**t, "category": "cup", "color": "blue"}, t) == "SU"
    assert categorise(("color",), True, None, t) == "O"


def test_rt_outlier_rule():
    rts = [900, 1000, 1100, 1000, 950, 1050, 50, 9000]
    t = pd.DataFrame({"participant": "p01", "correct": True, "rt_ms": rts})
    t = pd.concat([t, pd.DataFrame({"participant": ["p01"], "correct": [False], "rt_ms": [10.0]})])
    flagged = flag_outliers(t, RTRule())
    assert len(flagged) == 8  # the wrong trial is not an RT of a correct answer
    assert flagged.loc[flagged["outlier"], "rt_ms"].tolist() == [50, 9000]
    s = summary(t).set_index("participant")
    assert s.loc["all", "kept"] == 6 and s.loc["all", "median_ms"] == 1000
