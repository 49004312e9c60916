"""scenegen throughput against the raw PyBullet floor, worker scaling, the README's main job,
and resident memory over many scenes.  Every figure is measured in this run.

    python benchmarks/bench_scenegen.py            # everything (~10 minutes on 2 cores)
    python benchmarks/bench_scenegen.py --quick    # smaller counts, same comparisons

The raw floor: scenegen's PyBullet calls for each scene (body creation, every physics step, the
rest checks, the render) are recorded once, then replayed straight against PyBullet in a bare
loop.  That is the cost of the same physics and render calls without anything scenegen adds
(placement, labels, visible fractions, PNG encoding, JSON, files, worker processes).
"""
from __future__ import annotations

import argparse
import gc
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from scenegen import bodies, scene, sim as sim_mod
from scenegen.config import GenConfig, RunOptions
from scenegen.worlds import DEFAULT_WORLD, WORLDS
from scenegen.generate import generate, png_bytes
from scenegen._pybullet import pybullet as p


class Recorder:
    """Stands in for the pybullet module and logs every call made through it."""

    def __init__(self):
        self.log: list[tuple[str, tuple, dict]] = []

    def __getattr__(self, name):
        real = getattr(p, name)
        if not callable(real):
            return real

        def call(*args, **kw):
            self.log.append((name, args, kw))
            return real(*args, **kw)
        return call


def record_calls(cfg: GenConfig, n: int) -> list[list]:
    modules = (sim_mod, bodies, scene)
    rec = Recorder()
    saved = [m.p for m in modules]
    for m in modules:
        m.p = rec
    logs = []
    try:
        s = sim_mod.Sim()
        for i in range(n):
            rec.log = []
            scene.build_scene(s, cfg, i)
            logs.append(rec.log)
        rec.log = []  # the disconnect below is no part of any scene
        s.close()
    finally:
        for m, old in zip(modules, saved):
            m.p = old
    return logs


def replay(logs: list[list]) -> float:
    cid = p.connect(p.DIRECT)
    t = time.perf_counter()
    for log in logs:
        for name, args, kw in log:
            if "physicsClientId" in kw:
                kw = {**kw, "physicsClientId": cid}
            getattr(p, name)(*args, **kw)
    dt = time.perf_counter() - t
    p.disconnect(cid)
    return dt


def run_scenegen(cfg: GenConfig, workers: int) -> float:
    out = Path(tempfile.mkdtemp(prefix="bench-"))
    try:
        t = time.perf_counter()
        generate(cfg, RunOptions(out=str(out / "d"), workers=workers), progress=False)
        return time.perf_counter() - t
    finally:
        shutil.rmtree(out)


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_growth(n: int, world: str) -> tuple[float, float, float]:
    """RSS after 20 warm-up scenes and after n, for a worker's loop (scene + PNG encoding)."""
    cfg = GenConfig(scenes=n, width=320, height=240, box_objects=(5, 20), layout="mixed",
                    world=world)
    s = sim_mod.Sim()
    base = None
    for i in range(n):
        rec, rgb, mask = scene.build_scene(s, cfg, i)
        png_bytes(rgb), png_bytes(mask)
        if i == 19:
            gc.collect()
            base = rss_mb()
    gc.collect()
    end = rss_mb()
    s.close()
    return base, end, end - base


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer scenes; same comparisons")
    ap.add_argument("--scenes", type=int, help="scenes per throughput run (default 40)")
    ap.add_argument("--memory-scenes", type=int, help="scenes in the memory run (default 1000)")
    ap.add_argument("--skip-main-job", action="store_true", help="skip `scenegen --scenes 300`")
    ap.add_argument("--world", default=DEFAULT_WORLD, choices=list(WORLDS),
                    help=f"the world of every run (default {DEFAULT_WORLD}, scenegen's)")
    args = ap.parse_args()
    n = args.scenes or (12 if args.quick else 40)
    n_mem = args.memory_scenes or (200 if args.quick else 1000)
    cfg = GenConfig(scenes=n, layout="boxes", width=640, height=480, box_objects=(30, 30),
                    world=args.world)
    print(f"scenegen benchmark: world {args.world}, {n} scenes, boxes layout, 640x480, "
          f"30 objects, {os.cpu_count()} cores\n")

    logs = record_calls(cfg, n)
    steps = [sum(1 for c in log if c[0] == "stepSimulation") for log in logs]
    raw_s = replay(logs)
    raw = n / raw_s
    one_s = run_scenegen(cfg, 1)
    two_s = run_scenegen(cfg, 2)
    one, two = n / one_s, n / two_s
    rows = [("raw PyBullet replay (floor), 1 process", raw_s, raw, "baseline"),
            ("scenegen --workers 1", one_s, one, f"{one / raw:.2f} x raw"),
            ("scenegen --workers 2", two_s, two, f"{two / one:.2f} x 1 worker")]
    print(f"physics steps per scene: mean {np.mean(steps):.0f}, min {min(steps)}, max {max(steps)}")
    print(f"{'run':<42}{'seconds':>9}{'scenes/s':>10}  comparison")
    for name, secs, rate, cmp in rows:
        print(f"{name:<42}{secs:>9.2f}{rate:>10.2f}  {cmp}")
    checks = [("scenegen reaches >= 0.9 of raw throughput", one / raw >= 0.9, f"{one / raw:.2f}"),
              ("2 workers >= 1.9 x 1 worker", two / one >= 1.9, f"{two / one:.2f}")]

    if not args.skip_main_job:
        out = Path(tempfile.mkdtemp(prefix="bench-main-"))
        exe = Path(sys.executable).with_name("scenegen")
        t = time.perf_counter()
        r = subprocess.run([str(exe), "--scenes", "300", "--out", str(out / "dataset"), "--quiet",
                            "--world", args.world], capture_output=True, text=True)
        main_s = time.perf_counter() - t
        shutil.rmtree(out)
        print(f"\n`scenegen --scenes 300` (defaults, all cores): {main_s:.1f} s "
              f"({300 / main_s:.2f} scenes/s); {r.stdout.strip()}")
        checks.append(("`scenegen --scenes 300` <= 120 s", r.returncode == 0 and main_s <= 120,
                       f"{main_s:.0f} s"))

    base, end, growth = memory_growth(n_mem, args.world)
    print(f"\nresident memory over {n_mem} scenes (mixed, 320x240): {base:.0f} MB after 20, "
          f"{end:.0f} MB at the end, growth {growth:+.1f} MB; peak "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    checks.append((f"RSS growth over {n_mem} scenes < 50 MB", growth < 50, f"{growth:+.1f} MB"))

    print("\ntargets:")
    for name, ok, value in checks:
        print(f"  [{'ok' if ok else 'MISSED'}] {name}: {value}")
    return 0 if all(ok for _, ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
