"""``mtcm experiment --jobs``: runs in parallel worker processes give the rows and weights of
runs made one after another, and a protocol rerun finds its finished runs instead of redoing
them."""
from __future__ import annotations

import csv

import pytest
import torch

from model.cli import main as mtcm
from model.experiment import run_protocol

# A delta_c sweep too, so that a worker meets runs of two context caches.
PROTOCOL = dict(variants=("mtcm", "full"), seeds=(0,), delta_cs=(0, 50), epochs=1,
                progress=False, threads=1)


def weights(run_dir):
    return torch.load(run_dir / "best.pt", weights_only=False)["model"]


def test_two_jobs_give_the_rows_and_weights_of_one(tiny, tmp_path):
    one = run_protocol([str(tiny)], tmp_path / "one", jobs=1, **PROTOCOL)
    two = run_protocol([str(tiny)], tmp_path / "two", jobs=2, **PROTOCOL)
    assert [(r["variant"], r["delta_c"]) for r in two] == [("mtcm", 50), ("full", 50),
                                                           ("full", 0)]  # plan order
    assert one == two
    for name in ("mtcm-dc50-s0", "full-dc50-s0", "full-dc0-s0"):
        a, b = weights(tmp_path / "one" / "runs" / name), weights(tmp_path / "two" / "runs" / name)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    table = list(csv.DictReader(open(tmp_path / "two" / "results.csv")))
    assert [float(r["top1"]) for r in table] == [r["top1"] for r in two]


def test_a_rerun_protocol_keeps_its_finished_runs(tiny, tmp_path):
    """A protocol stopped after its first run (here: one asked for only that run) and started
    again with the whole plan trains only what is missing."""
    first = run_protocol([str(tiny)], tmp_path, jobs=1, **{**PROTOCOL, "variants": ("mtcm",)})
    done = tmp_path / "runs" / "mtcm-dc50-s0" / "last.pt"
    stamp = done.stat().st_mtime_ns
    rows = run_protocol([str(tiny)], tmp_path, jobs=2, **PROTOCOL)
    assert done.stat().st_mtime_ns == stamp  # not trained again
    assert rows[0] == first[0] and (tmp_path / "runs" / "full-dc50-s0" / "best.pt").exists()


def test_jobs_must_be_a_positive_whole_number(tiny, tmp_path, capsys):
    for bad, says in (("0", "--jobs must be at least 1, got 0"),
                      ("two", "expected a whole number")):
        with pytest.raises(SystemExit):
            mtcm(["experiment", str(tiny), "--out", str(tmp_path), "--jobs", bad])
        assert says in capsys.readouterr().err
    with pytest.raises(ValueError, match="jobs must be at least 1, got 0"):
        run_protocol([str(tiny)], tmp_path, jobs=0, **PROTOCOL)
    assert not (tmp_path / "runs").exists()


def test_a_protocol_that_fails_part_way_leaves_the_tables_of_its_finished_runs(
        tiny, tmp_path, monkeypatch):
    import model.experiment as experiment
    real = experiment.one_run

    def second_run_fails(spec, sets=None):
        if spec.variant == "full":
            raise RuntimeError("killed")
        return real(spec, sets)

    monkeypatch.setattr(experiment, "one_run", second_run_fails)
    with pytest.raises(RuntimeError, match="killed"):
        run_protocol([str(tiny)], tmp_path, jobs=1, **PROTOCOL)
    table = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert [(r["variant"], r["delta_c"]) for r in table] == [("mtcm", "50")]
    assert "| MTCM (no attention branches) | 1 |" in (tmp_path / "tables.md").read_text()
    monkeypatch.setattr(experiment, "one_run", real)
    rows = run_protocol([str(tiny)], tmp_path, jobs=1, **PROTOCOL)  # the same command again
    assert len(list(csv.DictReader(open(tmp_path / "results.csv")))) == len(rows) == 3
