"""benchmarks/freeform/targets.py: the target checks and its one-line errors (scoring itself is
`mtcm eval --json`, tested with the model)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "freeform"))

import targets  # noqa: E402

SCRIPT = Path(targets.__file__)


def test_targets_hold_only_at_the_issue_thresholds():
    dev, gap, test, src = (targets.TARGETS[k][1] for k in
                           ("dev_human", "gap", "test_template", "test_source"))
    assert dev(0.88, None) and not dev(0.8799, None)
    assert gap(0.04, None) and not gap(0.0401, None)
    assert test(0.90, None) and not test(0.8999, None)
    assert src(0.95, 0.95) and not src(0.949, 0.95) and src(0.1, None)


def test_summary_is_mean_and_sd_over_runs():
    rows = [dict.fromkeys(targets.COLUMNS, v) for v in (0.7, 0.8, 0.9)]
    m, sd = targets.summary(rows)["dev_human"]
    assert abs(m - 0.8) < 1e-12 and abs(sd - 0.1) < 1e-12


def test_a_run_without_a_checkpoint_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "nothing"), "--test", "x"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "no best.pt there" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path), "--test", "x", "--baseline",
                        "name"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "--baseline needs a name and at least one run" in r.stderr
