"""The study end to end on real parts: `study sample` → `annotate study --items` → subjects
answering through annotate's trial API → `annotate export` → two real MTCM-AB runs with
`mtcm predict` → `study report`.  Expected figures are recomputed here from the contract files
with plain Python, never typed in."""
from __future__ import annotations

import json
import shutil
import statistics
from collections import defaultdict
from pathlib import Path

import pytest

from annotate.cli import main as annotate
from model.cli import main as mtcm
from study.cli import main as study

SKILLS = {0: 1.0, 1: 0.75, 2: 0.5}  # share of trials each subject answers by clicking the target


def clicks(app, s, right: bool):
    from annotate.db import connect
    row = connect(app.config["DATABASE"]).execute(
        "SELECT t.scene_id, t.target_id FROM trial_items t JOIN sessions s ON s.id = t.session_id "
        "WHERE t.idx = ? AND s.id = (SELECT id FROM sessions ORDER BY rowid DESC LIMIT 1)",
        (s["idx"],)).fetchone()
    objs = app.extensions["fetchlab_dataset"].scenes[row["scene_id"]]["objects"]
    target = next(o for o in objs if o["object_id"] == row["target_id"])
    obj = target if right else max((o for o in objs if o is not target),
                                   key=lambda o: o["bbox"][2] * o["bbox"][3])
    x, y, w, h = obj["bbox"]
    return x + w / 2, y + h / 2


def run_subjects(ds: Path, db: Path):
    from annotate import create_app
    from conftest import Actions
    app = create_app({"DATASET": str(ds), "DATABASE": str(db), "TESTING": True,
                      "WTF_CSRF_ENABLED": False, "SECRET_KEY": "t"})
    act = Actions(app)
    for k, skill in SKILLS.items():
        c = act.join("subject")
        assert c.post("/study/", data={"consent": "yes"}).status_code == 302
        s, n = c.get("/api/study/state").get_json(), 0
        while not s.get("finished"):
            right = s["practice"] or (n * 7 + k) % 8 < 8 * skill
            x, y = clicks(app, s, right)
            r = c.post("/api/study/answer", json={"idx": s["idx"], "x": x, "y": y,
                                                  "rt_ms": 700.0 + 37 * n + 90 * k})
            assert r.status_code == 200, r.data
            s, n = r.get_json()["next"], n + 1


@pytest.fixture(scope="module")
def study_ds(ann_dataset, tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    ds = root / "ds"
    shutil.copytree(ann_dataset, ds)
    assert study(["sample", str(ds), "--n", "12", "--split", "train", "--practice", "1",
                  "--name", "pilot", "--seed", "3"]) == 0
    db = root / "a.sqlite3"
    assert annotate(["study", str(ds), "--db", str(db), "--items",
                     str(ds / "studies" / "pilot.json"), "--catch", "1"]) == 0
    run_subjects(ds, db)
    assert annotate(["export", str(ds), "--db", str(db)]) == 0
    for seed in (0, 1):
        run = root / f"run{seed}"
        assert mtcm(["train", str(ds), "--out", str(run), "--epochs", "6", "--seed", str(seed),
                     "--quiet"]) == 0
        assert mtcm(["predict", str(run / "last.pt"), str(ds), "--run", f"full-s{seed}",
                     "--split", "train", "--quiet"]) == 0
    return ds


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
                  "--study", "1"]) == 0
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
    assert f"{h_mean:.1f} ± {h_sd:.3f}" in md or f"{h_mean:.1f} ± {h_sd:.1f}" in md
    assert f"human {h_mean:.1f} ± {h_sd:.2f} (3 subjects)" in said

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
    ds = variant(study_ds, tmp_path, trials=best,
                 runs={"oracle-a": oracle(study_ds, "oracle-a"),
                       "oracle-b": oracle(study_ds, "oracle-b")})
    assert study(["report", str(ds), "--resamples", "999"]) == 0, capsys.readouterr().err
    md = (ds / "report" / "report.md").read_text()
    assert "needs at least 2 subjects and 2 runs" in md
    assert "needs at least 2 raters" in md
    assert "No item where the human majority and the model majority differ" in md
    assert "100.0 ± –" in md and "100.0 ± 0.000" in md
    assert "equivalent within ±5.0 points" in md  # identical on every item
    assert not list((ds / "report" / "gallery").glob("*.png"))


def test_everyone_right_makes_kappa_undefined(study_ds, tmp_path):
    best = [t for t in read(study_ds / "trials.jsonl") if t["participant"] == "p01"]
    twin = [{**t, "trial_id": t["trial_id"] + "-twin", "session_id": "twin", "participant": "p09"}
            for t in best]
    ds = variant(study_ds, tmp_path, trials=best + twin)
    assert study(["report", str(ds), "--resamples", "999"]) == 0
    md = (ds / "report" / "report.md").read_text()
    assert "raw agreement 1.000" in md and "kappa is undefined" in md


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
    items = {t["instruction_id"] for t in trials}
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
