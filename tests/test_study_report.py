"""The study end to end on real parts (tests/study_fixture.py): `study sample` → `annotate
study --items` → subjects answering through annotate's trial API → `annotate export` → two real
MTCM-AB runs with `mtcm predict` → `study report`.  Expected figures are recomputed here from the
contract files with plain Python, never typed in.  The sample is drawn from the split the runs
trained on, so the report refuses them unless told --allow-in-sample."""
from __future__ import annotations

import json
import shutil
import statistics
from collections import defaultdict
from pathlib import Path

import pytest

from annotate.cli import main as annotate
from study.cli import main as study


@pytest.fixture(scope="module")
def study_ds(ann_dataset, tmp_path_factory):
    from study_fixture import build
    return build(ann_dataset, tmp_path_factory)


def read(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_sample_is_stratified_seeded_and_loaded_by_annotate(study_ds, tmp_path):
    sample = json.loads((study_ds / "studies" / "pilot.json").read_text())
    instr = {r["instruction_id"]: r for r in read(study_ds / "instructions.jsonl")}
    assert len(sample["items"]) == 12 and len(sample["practice"]) == 1
    assert not set(sample["items"]) & set(sample["practice"])
    assert all(instr[i]["split"] == "train" for i in sample["items"])
    assert sum(s["chosen"] for s in sample["strata"]) == 12 and sample["seed"] == 3
    # Every stratum that fits is represented, and the sample is a pure function of the seed.
    assert all(s["chosen"] >= 1 for s in sample["strata"]) or len(sample["strata"]) > 12
    copy = tmp_path / "ds"
    shutil.copytree(study_ds, copy, ignore=shutil.ignore_patterns("predictions", "trials.jsonl"))
    assert study(["sample", str(copy), "--n", "12", "--split", "train", "--practice", "1",
                  "--name", "pilot", "--seed", "3"]) == 0
    assert (copy / "studies" / "pilot.json").read_bytes() == \
        (study_ds / "studies" / "pilot.json").read_bytes()
    assert study(["sample", str(copy), "--n", "12", "--split", "train", "--practice", "1",
                  "--name", "other", "--seed", "4"]) == 0
    assert json.loads((copy / "studies" / "other.json").read_text())["items"] != sample["items"]
    # annotate served exactly these items to every subject.
    trials = read(study_ds / "trials.jsonl")
    for p in {t["participant"] for t in trials}:
        mine = [t for t in trials if t["participant"] == p]
        assert sorted(t["instruction_id"] for t in mine if not t["practice"]) == sample["items"]
        assert [t["instruction_id"] for t in mine if t["practice"]] == sample["practice"]


def expected_accuracy(records, key):
    acc = defaultdict(list)
    for r in records:
        acc[r[key]].append(r["ok"])
    return {k: sum(v) / len(v) for k, v in acc.items()}


def test_report_end_to_end(study_ds, tmp_path, capsys):
    out = tmp_path / "report"
    assert study(["report", str(study_ds), "--out", str(out), "--resamples", "999",
                  "--study", "1", "--allow-in-sample"]) == 0
    said = capsys.readouterr().out
    instr = {r["instruction_id"]: r for r in read(study_ds / "instructions.jsonl")}
    trials = [{**t, "ok": t["chosen_target_id"] == instr[t["instruction_id"]]["target_id"]}
              for t in read(study_ds / "trials.jsonl") if not t["practice"]]
    preds = [{**p, "ok": p["predicted_target_id"] == instr[p["instruction_id"]]["target_id"]}
             for f in sorted((study_ds / "predictions").glob("*.jsonl")) for p in read(f)
             if p["instruction_id"] in {t["instruction_id"] for t in trials}]
    human = expected_accuracy(trials, "participant")
    model = expected_accuracy(preds, "run")
    assert len(human) == 3 and len(model) == 2
    assert len(set(human.values())) > 1  # the subjects really differ

    import pandas as pd
    per_subject = pd.read_csv(out / "per_subject.csv").set_index("participant")
    for p, a in human.items():
        assert per_subject.loc[p, "accuracy"] == pytest.approx(a)
        assert per_subject.loc[p, "ci_low"] <= a <= per_subject.loc[p, "ci_high"]
    per_run = pd.read_csv(out / "per_run.csv").set_index("run")
    for r, a in model.items():
        assert per_run.loc[r, "accuracy"] == pytest.approx(a)
    h_mean = statistics.mean(100 * a for a in human.values())
    h_sd = statistics.stdev(100 * a for a in human.values())
    md = (out / "report.md").read_text()
    assert f"{h_mean:.1f} ± {h_sd:.1f}" in md
    assert f"human {h_mean:.1f} ± {h_sd:.1f} (3 subjects)" in said

    # The gallery holds exactly the items where the majorities differ in correctness.
    by_item = defaultdict(lambda: {"h": [], "m": []})
    for t in trials:
        by_item[t["instruction_id"]]["h"].append(t["ok"])
    for p in preds:
        by_item[p["instruction_id"]]["m"].append(p["ok"])

    def majority(v):
        s = sum(v) / len(v)
        return None if s == 0.5 else s > 0.5
    differ = [i for i, v in by_item.items() if None not in (majority(v["h"]), majority(v["m"]))
              and majority(v["h"]) != majority(v["m"])]
    assert sorted(p.stem for p in (out / "gallery").glob("*.png")) == sorted(differ)
    for section in ("Table I row", "Welch", "McNemar", "bootstrap", "TOST", "Fleiss",
                    "By instruction tag", "By layout", "Table IV", "Response times",
                    "Minimum detectable difference"):
        assert section in md, section
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 3 + len(differ)  # standalone: figures inside
    assert "<script" not in page
    assert any(w in md for w in ("No difference detected", "more accurate", "equivalent within"))
    errors = pd.read_csv(out / "errors_human.csv")
    assert errors["errors"].sum() == sum(not t["ok"] for t in trials)
    # Trained on the sample's own (train-split) scenes, allowed: said first, and beside each run.
    assert md.split("## Conclusion\n\n")[1].startswith(
        "In-sample: runs full-s0, full-s1 are reported in-sample (--allow-in-sample)")
    assert set(per_run["in_sample"]) == {"in-sample (12 of 12 items)"}
    # 3 subjects against 2 runs: the Welch test's t-based MDD is huge, and the report says so.
    assert "Small sample: with 3 subjects and 2 runs the Welch test can " in md


# --------------------------------------------------------------------------- degenerate inputs

def variant(study_ds: Path, tmp_path: Path, trials=None, runs=None) -> Path:
    """A copy of the study dataset with its trials or prediction runs replaced."""
    ds = tmp_path / "v"
    shutil.copytree(study_ds, ds)
    if trials is not None:
        (ds / "trials.jsonl").write_text("".join(json.dumps(t) + "\n" for t in trials))
    if runs is not None:
        shutil.rmtree(ds / "predictions")
        (ds / "predictions").mkdir()
        for name, recs in runs.items():
            (ds / "predictions" / f"{name}.jsonl").write_text(
                "".join(json.dumps(r) + "\n" for r in recs))
    return ds


def oracle(study_ds: Path, name: str) -> list[dict]:
    """A run that is right on every item (its records derived from a real run's)."""
    instr = {r["instruction_id"]: r for r in read(study_ds / "instructions.jsonl")}
    return [{**p, "run": name, "predicted_target_id": instr[p["instruction_id"]]["target_id"]}
            for p in read(study_ds / "predictions" / "full-s0.jsonl")]


def test_single_subject_all_correct_and_no_disagreement(study_ds, tmp_path, capsys):
    best = [t for t in read(study_ds / "trials.jsonl") if t["participant"] == "p01"]
    assert all(t["correct"] for t in best)  # p01 clicks every target
    ds = variant(study_ds, tmp_path, trials=best,  # runs without predictions/RUN.json
                 runs={"oracle-a": oracle(study_ds, "oracle-a"),
                       "oracle-b": oracle(study_ds, "oracle-b")})
    assert study(["report", str(ds), "--resamples", "999"]) == 0, capsys.readouterr().err
    md = (ds / "report" / "report.md").read_text()
    assert "too few to test (n = 1 subject, 2 runs): needs at least 2 subjects and 2 runs" in md
    assert "too few to rate agreement (n = 1 subject" in md
    assert "No item where the human majority and the model majority differ" in md
    assert "100.0 ± –" in md and "100.0 ± 0.0 " in md
    assert "equivalent within ±5.0 points" in md  # identical on every item
    assert not list((ds / "report" / "gallery").glob("*.png"))
    assert "| oracle-a | 12 | 12 | 100.0 | 75.8 | 100.0 | unknown (no predictions/RUN.json) |" in md


def test_everyone_right_makes_kappa_undefined(study_ds, tmp_path):
    best = [t for t in read(study_ds / "trials.jsonl") if t["participant"] == "p01"]
    twin = [{**t, "trial_id": t["trial_id"] + "-twin", "session_id": "twin", "participant": "p09"}
            for t in best]
    ds = variant(study_ds, tmp_path, trials=best + twin)
    assert study(["report", str(ds), "--resamples", "999", "--allow-in-sample"]) == 0
    md = (ds / "report" / "report.md").read_text()
    assert "| raw agreement | 100.0% |" in md and "kappa is undefined" in md
    assert "| Gwet's AC1 | 1.000 |" in md  # AC1 stays defined where kappa is not


# --------------------------------------------------------------------------- bad inputs

def report_error(ds: Path, capsys, *extra) -> str:
    before = {p: p.read_bytes() for p in ds.rglob("*.jsonl")}
    assert study(["report", str(ds), *extra]) == 2
    assert {p: p.read_bytes() for p in ds.rglob("*.jsonl")} == before  # nothing touched
    return capsys.readouterr().err


def test_mismatched_inputs_are_named(study_ds, tmp_path, capsys):
    trials = read(study_ds / "trials.jsonl")
    ds = variant(study_ds, tmp_path, trials=trials + [{**trials[-1], "trial_id": "t-x",
                                                       "instruction_id": "i-nope"}])
    assert "1 trials refer to unknown instructions: i-nope" in report_error(ds, capsys)
    shutil.rmtree(ds)
    ds = variant(study_ds, tmp_path, trials=trials + [trials[-1]])
    assert f"trial ids repeated: {trials[-1]['trial_id']}" in report_error(ds, capsys)
    shutil.rmtree(ds)
    again = {**trials[-1], "trial_id": "t-again"}
    ds = variant(study_ds, tmp_path, trials=trials + [again])
    err = report_error(ds, capsys)
    assert "the same participant answered the same instruction more than once" in err
    assert f"{again['participant']}/{again['instruction_id']}" in err
    shutil.rmtree(ds)
    wrong = next(t for t in trials if not t["correct"])
    lie = [{**t, "correct": True} if t is wrong else t for t in trials]
    ds = variant(study_ds, tmp_path, trials=lie)
    assert f"trial {wrong['trial_id']} says correct=True" in report_error(ds, capsys)
    shutil.rmtree(ds)
    items = {t["instruction_id"] for t in trials if not t["practice"] and not t.get("catch")}
    short = [p for p in read(study_ds / "predictions" / "full-s1.jsonl")
             if p["instruction_id"] != sorted(items)[0]]
    ds = variant(study_ds, tmp_path, runs={"full-s0": read(study_ds / "predictions" /
                                                          "full-s0.jsonl"), "full-s1": short})
    assert "predictions/full-s1.jsonl does not cover 1 of the 12 study items" in \
        report_error(ds, capsys)
    assert "no run named nope" in report_error(ds, capsys, "--runs", "full-s0,nope")
    assert "no trials of study 7 (studies present: 1)" in report_error(ds, capsys, "--study", "7")
    shutil.rmtree(ds)
    ds = variant(study_ds, tmp_path, runs={})
    assert "no model runs" in report_error(ds, capsys)
    (ds / "trials.jsonl").write_text((study_ds / "trials.jsonl").read_text() + "{torn\n")
    assert f"trials.jsonl:{len(trials) + 1}" in report_error(ds, capsys)


def test_bad_arguments_fail_loudly(study_ds, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        study(["report", str(study_ds), "--margin", "5"])
    assert e.value.code == 2 and "must lie between 0 and 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        study(["report", str(study_ds), "--marg", "0.1"])  # no abbreviations
    assert "unrecognized arguments" in capsys.readouterr().err
    assert study(["sample", str(study_ds), "--n", "5000", "--split", "train"]) == 2
    assert "cannot draw 5000 items" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "something else", "items": []}))
    assert annotate(["study", str(study_ds), "--db", str(tmp_path / "x.db"), "--items",
                     str(bad)]) == 2
    assert "not a study sample" in capsys.readouterr().err
    sample = json.loads((study_ds / "studies" / "pilot.json").read_text())
    bad.write_text(json.dumps({**sample, "items": sample["items"] + ["i-ghost"]}))
    assert annotate(["study", str(study_ds), "--db", str(tmp_path / "x.db"), "--items",
                     str(bad)]) == 2
    assert "1 instructions this dataset lacks, e.g. i-ghost" in capsys.readouterr().err


def test_without_the_study_extra_the_cli_says_what_to_install(tmp_path):
    import subprocess
    import sys
    code = ("import sys; sys.modules['pandas'] = None\n"  # as if pandas were not installed
            "from study.cli import main; sys.exit(main(['report', 'nowhere']))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 2 and "pip install -e '.[study]'" in r.stderr and "pandas" in r.stderr


# --------------------------------------------------------------------------- in-sample guard

def study_scenes(ds: Path) -> list[str]:
    instr = {r["instruction_id"]: r for r in read(ds / "instructions.jsonl")}
    items = json.loads((ds / "studies" / "pilot.json").read_text())["items"]
    return sorted({instr[i]["scene_id"] for i in items})


def test_in_sample_runs_are_refused_in_one_line(study_ds, tmp_path, capsys):
    ds = variant(study_ds, tmp_path)  # a copy elsewhere: scenes match by content, not by path
    out = tmp_path / "r" / "report"
    assert study(["report", str(ds), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    # Both runs trained on the train split, where every one of the 12 items lies.
    assert f"run full-s0 trained on the scenes of 12 of the 12 study items (e.g. scene " \
           f"{study_scenes(study_ds)[0]}) (and 1 more run)" in err
    assert "--allow-in-sample" in err
    assert not (tmp_path / "r").exists() and not (ds / "report").exists()


def test_runs_that_never_saw_the_study_scenes_pass(study_ds, tmp_path):
    ds = variant(study_ds, tmp_path)
    seen = set(study_scenes(study_ds))
    for side in (ds / "predictions").glob("*.json"):  # full-s0 as if trained on other scenes,
        rec = json.loads(side.read_text())           # full-s1 with its training data unknown
        for t in rec["training"]:
            t["scenes"] = None if rec["run"] == "full-s1" else {
                k: v for k, v in t["scenes"].items() if k not in seen}
        side.write_text(json.dumps(rec))
    assert study(["report", str(ds), "--resamples", "99"]) == 0
    import pandas as pd
    per_run = pd.read_csv(ds / "report" / "per_run.csv").set_index("run")["in_sample"]
    assert per_run.to_dict() == {"full-s0": "no",
                                 "full-s1": "unknown (its training scenes are not recorded)"}
    assert "In-sample" not in (ds / "report" / "report.md").read_text()


# --------------------------------------------------------------------------- exclusions

def excluded(out: Path) -> dict:
    import pandas as pd
    t = pd.read_csv(out / "exclusions.csv")
    return dict(zip(t.loc[t["excluded"], "participant"], t.loc[t["excluded"], "reasons"]))


def test_exclusions_are_applied_listed_and_checked_for_sensitivity(study_ds, tmp_path):
    import pandas as pd
    trials = read(study_ds / "trials.jsonl")
    scored = [t for t in trials if not t["practice"]]
    catch = {t["participant"]: t["correct"] for t in scored if t["catch"]}
    missed = sorted(p for p, ok in catch.items() if not ok)
    assert missed and len(missed) < len(catch)  # the weakest subject missed its catch trial
    ds = variant(study_ds, tmp_path)
    out = ds / "r"
    assert study(["report", str(ds), "--out", str(out), "--allow-in-sample", "--resamples", "99",
                  "--min-catch-accuracy", "0.5"]) == 0
    assert excluded(out) == {p: "catch trials 0.0% right, under 50.0%" for p in missed}
    assert set(pd.read_csv(out / "per_subject.csv")["participant"]) == set(catch) - set(missed)
    sens = pd.read_csv(out / "sensitivity.csv")
    assert sens["subjects"].tolist() == [len(catch) - len(missed), len(catch)]
    kept = [t for t in scored if t["participant"] not in missed]
    assert sens["human_mean"][0] == pytest.approx(statistics.mean(
        100 * statistics.mean(t["correct"] for t in kept if t["participant"] == p)
        for p in set(catch) - set(missed)))
    md = (out / "report.md").read_text()
    assert f"Without the exclusions ({len(catch)} subjects instead of " \
           f"{len(catch) - len(missed)})" in md
    assert "catch-trial accuracy under 50.0% (--min-catch-accuracy)" in md
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["settings"]["exclusions"]["catch_rules"] == {
        "1": {"min": 0.5, "source": "--min-catch-accuracy"}}
    assert prov["studies"] == [{"study_id": 1, "name": "pilot", "split": "train",
                                "subjects_before": 3, "subjects_after": 3 - len(missed)}]


def test_a_studys_own_rule_and_the_rt_and_completeness_rules(study_ds, tmp_path):
    trials = read(study_ds / "trials.jsonl")
    missed = {t["participant"] for t in trials if t["catch"] and not t["correct"]}
    ruled = [{**t, "study_exclusion": {"min_catch_accuracy": 0.8}} for t in trials]
    ds = variant(study_ds, tmp_path, trials=ruled)
    assert study(["report", str(ds), "--allow-in-sample", "--resamples", "99"]) == 0
    assert set(excluded(ds / "report")) == missed
    assert "catch-trial accuracy under 80.0% (study 1's own rule)" in \
        (ds / "report" / "report.md").read_text()
    shutil.rmtree(ds)
    # p01 answers fastest: a median-RT floor between p01's and p03's median excludes p01 alone.
    rts = {p: statistics.median(t["rt_ms"] for t in trials if t["participant"] == p
                                and not t["practice"]) for p in ("p01", "p02", "p03")}
    assert rts["p01"] < rts["p02"] < rts["p03"]
    floor = (rts["p01"] + rts["p02"]) / 2
    assert study(["report", str(study_ds), "--out", str(tmp_path / "rt"), "--allow-in-sample",
                  "--resamples", "99", "--min-median-rt", str(floor)]) == 0
    assert excluded(tmp_path / "rt") == {"p01": f"median RT {rts['p01']:.0f} ms, under "
                                                f"{floor:g} ms"}
    # p02 answered 5 of the 12 items: under the default completeness of 50%.
    drop = [t["trial_id"] for t in trials if t["participant"] == "p02" and not t["practice"]][5:]
    ds = variant(study_ds, tmp_path, trials=[t for t in trials if t["trial_id"] not in drop])
    assert study(["report", str(ds), "--allow-in-sample", "--resamples", "99"]) == 0
    assert excluded(ds / "report") == {"p02": "answered 41.7% of the items, under 50.0%"}


def test_excluding_everyone_is_one_line(study_ds, capsys):
    assert study(["report", str(study_ds), "--allow-in-sample", "--min-median-rt",
                  "50000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "every one of the 3 subjects was excluded" in err


# --------------------------------------------------------------------------- bad input

def test_a_mistyped_path_is_one_line_and_creates_nothing(tmp_path, capsys):
    missing = tmp_path / "datset"
    for cmd in (["report", str(missing)], ["sample", str(missing)],
                ["report", str(missing), "--out", str(missing / "report")]):
        assert study(cmd) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "does not exist" in err, err
        assert not missing.exists()


@pytest.mark.parametrize("name", ["../x", "/tmp/x", "a/b", "", ".hidden", "annotate-studies"])
def test_unsafe_sample_names_are_refused(study_ds, capsys, name):
    before = sorted(p.name for p in (study_ds / "studies").iterdir())
    assert study(["sample", str(study_ds), "--name", name, "--n", "3", "--split", "train",
                  "--practice", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--name must be a plain file name" in err
    assert sorted(p.name for p in (study_ds / "studies").iterdir()) == before
    assert not (study_ds.parent / "x.json").exists()


def test_the_strata_message_says_how_many_exist_and_how_many_were_sampled(study_ds, tmp_path,
                                                                           capsys):
    from collections import Counter
    ds = variant(study_ds, tmp_path)
    scenes = {s["scene_id"]: s for s in read(ds / "scenes.jsonl")}
    pool = [r for r in read(ds / "instructions.jsonl") if r["split"] == "train"]
    freq = Counter(t for r in pool for t in r["tags"])
    strata = {(scenes[r["scene_id"]]["layout"],
               min(r["tags"], key=lambda t: (freq[t], t)) if r["tags"] else "untagged")
              for r in pool}
    assert len(strata) > 3
    assert study(["sample", str(ds), "--n", "3", "--split", "train", "--practice", "0",
                  "--name", "few"]) == 0
    out = capsys.readouterr().out
    assert f"3 items and 0 practice from 3 of the {len(strata)} strata (layout x tag; " \
           f"{len(strata) - 3} got no item, since --n 3 is below the number of strata)" in out
