"""Progress of runs in worker processes, shown by the process that waits for them.

Workers of ``mtcm experiment --jobs N`` cannot draw their own bars (N processes writing to one
terminal garble each other's lines), and a run on ds3000 + ds1000x6 is an hour in which the
protocol's bar does not move.  So each worker's ``train`` writes a small JSON file in its run
folder now and then, and the protocol process draws one bar per running run from those files.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from tqdm import tqdm

from scenegen.dataset import write_json_atomic

PROGRESS = "progress.json"


class ProgressFile:
    """Written by ``train``: where the run is, at most once every ``every`` seconds (and at
    every epoch's end), atomically, so that a reader never sees half a file."""

    def __init__(self, path: str | Path, every: float = 5.0):
        self.path, self.every = Path(path), every
        self.state: dict = {}
        self.written = float("-inf")

    def batch(self, epoch: int, epochs: int, step: int, steps: int, loss: float) -> None:
        self.state.update(epoch=epoch, epochs=epochs, step=step, steps=steps, loss=loss)
        if time.monotonic() - self.written >= self.every:
            self._write()

    def epoch_end(self, epoch: int, val_top1: float) -> None:
        self.state.update(epoch=epoch, step=self.state.get("steps", 0), val_top1=val_top1)
        self._write()

    def _write(self) -> None:
        write_json_atomic(self.path, self.state)
        self.written = time.monotonic()


def read_progress(path: Path) -> dict | None:
    """The last state a worker wrote, or None when there is none yet (or it cannot be read:
    a bar missing for a moment is better than a protocol stopped over a display)."""
    try:
        state = json.loads(path.read_text())
        return state if {"epoch", "epochs", "step", "steps"} <= state.keys() else None
    except (OSError, ValueError):
        return None


class WorkerBars:
    """One bar per run whose progress file was written since ``since`` (a time.time()), under
    the protocol's bar; a run's bar goes when the run is done."""

    def __init__(self, run_dirs: list[str], since: float, enabled: bool = True):
        self.run_dirs, self.since, self.enabled = run_dirs, since, enabled
        self.bars: dict[int, tqdm] = {}
        self.lines: dict[int, int] = {}  # each bar's line under the protocol's, reused when free

    def refresh(self, pending: set[int]) -> None:
        if not self.enabled:
            return
        for i in [i for i in self.bars if i not in pending]:
            self.bars.pop(i).close()
            del self.lines[i]
        for i in sorted(pending):
            path = Path(self.run_dirs[i]) / PROGRESS
            try:
                fresh = path.stat().st_mtime >= self.since
            except OSError:
                continue
            state = read_progress(path) if fresh else None
            if state is None:
                continue
            total = state["epochs"] * state["steps"]
            bar = self.bars.get(i)
            if bar is None:
                line = min(set(range(1, len(self.lines) + 2)) - set(self.lines.values()))
                self.lines[i] = line
                # mininterval 0: every poll draws what it read (polls are seconds apart).
                bar = self.bars[i] = tqdm(total=total, desc=Path(self.run_dirs[i]).name,
                                          unit="batch", position=line, leave=False,
                                          mininterval=0)
            bar.total = total
            at = (state["epoch"] - 1) * state["steps"] + state["step"]
            info = {"epoch": f"{state['epoch']}/{state['epochs']}"}
            if "loss" in state:
                info["loss"] = f"{state['loss']:.3f}"
            if "val_top1" in state:
                info["val"] = f"{state['val_top1']:.3f}"
            bar.set_postfix(info, refresh=False)
            bar.update(at - bar.n)  # through update, so that tqdm's rate and time left follow

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.bars.clear()
        self.lines.clear()
