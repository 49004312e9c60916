"""Runs in worker processes report their progress through a file in their run folder, from
which the protocol process draws their bars (``model.progress``)."""
from __future__ import annotations

import json
import os
import time

from model.progress import PROGRESS, ProgressFile, WorkerBars, read_progress


def test_a_progress_file_is_written_at_most_every_so_often_and_at_each_epoch_end(tmp_path):
    path = tmp_path / PROGRESS
    report = ProgressFile(path, every=3600)
    report.batch(1, 2, 1, 10, 0.9)
    report.batch(1, 2, 2, 10, 0.8)  # within the hour: not written
    assert json.loads(path.read_text()) == {"epoch": 1, "epochs": 2, "step": 1, "steps": 10,
                                            "loss": 0.9}
    report.epoch_end(1, 0.75)  # an epoch's end always is, with its val score
    assert json.loads(path.read_text()) == {"epoch": 1, "epochs": 2, "step": 10, "steps": 10,
                                            "loss": 0.8, "val_top1": 0.75}
    every_time = ProgressFile(tmp_path / "other.json", every=0)
    for step in (1, 2, 3):
        every_time.batch(2, 2, step, 10, 0.5)
        assert read_progress(tmp_path / "other.json")["step"] == step


def test_an_unreadable_or_partial_progress_file_reads_as_none(tmp_path):
    path = tmp_path / PROGRESS
    assert read_progress(path) is None  # not written yet
    path.write_text('{"epoch": 1, "ep')
    assert read_progress(path) is None
    path.write_text('{"epoch": 1}')
    assert read_progress(path) is None


def test_bars_follow_the_fresh_progress_of_pending_runs_only(tmp_path, capsys):
    dirs = [tmp_path / name for name in ("mtcm-dc50-s0", "full-dc50-s0", "lab-dc50-s0")]
    for d in dirs:
        d.mkdir()
    since = time.time()
    ProgressFile(dirs[0] / PROGRESS, every=0).batch(2, 2, 3, 10, 0.42)
    ProgressFile(dirs[1] / PROGRESS, every=0).batch(1, 2, 5, 10, 0.7)
    old = dirs[2] / PROGRESS  # an earlier command's file: no bar until the run writes anew
    ProgressFile(old, every=0).batch(1, 2, 9, 10, 0.1)
    os.utime(old, (since - 60, since - 60))
    bars = WorkerBars([str(d) for d in dirs], since)
    bars.refresh({0, 1, 2})
    assert sorted(bars.bars) == [0, 1]
    assert bars.bars[0].n == 13 and bars.bars[0].total == 20  # epoch 2, batch 3 of 10
    assert bars.bars[1].n == 5 and bars.lines == {0: 1, 1: 2}
    bars.refresh({1, 2})  # run 0 done: its bar goes and its line is free for the next
    ProgressFile(old, every=0).batch(1, 2, 1, 10, 0.3)
    bars.refresh({1, 2})
    assert sorted(bars.bars) == [1, 2] and bars.lines == {1: 2, 2: 1}
    bars.close()
    err = capsys.readouterr().err
    assert "mtcm-dc50-s0" in err and "epoch=2/2" in err and "loss=0.420" in err


def test_disabled_bars_draw_nothing(tmp_path, capsys):
    ProgressFile(tmp_path / PROGRESS, every=0).batch(1, 1, 1, 2, 0.5)
    bars = WorkerBars([str(tmp_path)], 0.0, enabled=False)
    bars.refresh({0})
    assert not bars.bars and capsys.readouterr().err == ""
