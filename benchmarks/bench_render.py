"""What shadows (and, optionally, the EGL plugin) cost per scene, each against its baseline in the
same run, interleaved, as ratios.

    python benchmarks/bench_render.py                 # world v2, boxes and room, 640x480, 10 scenes each
    python benchmarks/bench_render.py --quick         # 4 scenes each, fewer repeats
    python benchmarks/bench_render.py --egl           # also EGL (whatever GL it finds) vs TinyRenderer

Two measures, both with TinyRenderer:

- render only: each scene is built once, then rendered without and with shadows in the order
  off, on, on, off (repeated), so that drift in the machine's load falls on both alike;
- whole scene: ``build_scene`` (stage, objects, settling, render, labels, visible fractions) and
  the PNG encoding of image and mask, once without and once with shadows, alternating which goes
  first from scene to scene.

Each time is taken twice: wall clock and this process's CPU time.  On a machine shared with other
work the CPU time is the steadier of the two (it does not count the time the process waits for a
core).  Only ratios measured in this run are compared.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace

import numpy as np

from scenegen import scene
from scenegen.camera import CameraSpec
from scenegen.config import GenConfig
from scenegen.generate import png_bytes
from scenegen.sim import Sim

LIMIT = 1.5  # the issue's rule: shadows by default where they cost at most 1.5x


def camera_of(record: dict) -> CameraSpec:
    keep = ("eye", "target", "up", "fov", "width", "height", "near", "far")
    return CameraSpec(**{k: tuple(v) if isinstance(v, list) else v
                         for k, v in record["camera"].items() if k in keep})


class Clock:
    """Wall and CPU seconds of a block, added to the named total."""

    def __init__(self):
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}

    def time(self, name: str, fn):
        w, c = time.perf_counter(), time.process_time()
        out = fn()
        self.wall[name] = self.wall.get(name, 0.0) + time.perf_counter() - w
        self.cpu[name] = self.cpu.get(name, 0.0) + time.process_time() - c
        return out

    def ratio(self, a: str, b: str) -> tuple[float, float]:
        return self.wall[a] / self.wall[b], self.cpu[a] / self.cpu[b]


def render_only(sim: Sim, cfg: GenConfig, n: int, reps: int, clock: Clock, tag: str) -> None:
    for i in range(n):
        record, _rgb, _mask = scene.build_scene(sim, cfg, i)
        cam, light = camera_of(record), record["light"]
        for _ in range(reps):
            for shadows in (False, True, True, False):
                clock.time(f"{tag} render {'on' if shadows else 'off'}",
                           lambda: sim.render(cam, light, shadows))


def whole_scene(runs: dict[str, tuple[Sim, GenConfig]], n: int, clock: Clock, tag: str) -> None:
    """Scene i of every run (a Sim and a config), alternating which goes first."""
    names = list(runs)
    for i in range(n):
        for name in (names if i % 2 == 0 else names[::-1]):
            def one():
                _record, rgb, mask = scene.build_scene(*runs[name], i)
                png_bytes(rgb), png_bytes(mask)
            clock.time(f"{tag} scene {name}", one)


def egl_vs_tiny(cfg: GenConfig, n: int, clock: Clock, tag: str) -> str | None:
    """Whole scenes with a TinyRenderer and an EGL client of this process, alternating."""
    from scenegen.sim import EglUnavailable, probe_egl
    probe = probe_egl()
    if not (probe.loaded and probe.renders):
        return f"EGL not measured: {probe.why}"
    try:
        sims = {"tiny": Sim("tiny"), "egl": Sim("egl")}
    except EglUnavailable as e:
        return f"EGL not measured: {e}"
    try:
        whole_scene({name: (s, cfg) for name, s in sims.items()}, n, clock, tag)
    finally:
        for s in sims.values():
            s.close()
    return f"EGL renders on {probe.gl_renderer}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="4 scenes a layout, 2 repeats")
    ap.add_argument("--scenes", type=int, help="scenes a layout (default 10)")
    ap.add_argument("--reps", type=int, help="off/on/on/off render repeats a scene (default 3)")
    ap.add_argument("--world", default="v2", help="world (default v2)")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--egl", action="store_true", help="also time EGL against TinyRenderer")
    args = ap.parse_args()
    n = args.scenes or (4 if args.quick else 10)
    reps = args.reps or (2 if args.quick else 3)
    print(f"render cost: world {args.world}, {args.width}x{args.height}, TinyRenderer, {n} scenes "
          f"a layout, {reps} x (off, on, on, off) renders a scene; {os.cpu_count()} cores; "
          f"load average at start {os.getloadavg()[0]:.2f}\n")
    clock = Clock()
    sim = Sim("tiny")
    rows = []
    egl_notes = []
    for layout in ("boxes", "room"):
        base = GenConfig(scenes=n, layout=layout, world=args.world, width=args.width,
                         height=args.height, renderer="tiny", shadows=False)
        render_only(sim, base, n, reps, clock, layout)
        whole_scene({"off": (sim, base), "on": (sim, replace(base, shadows=True))}, n, clock,
                    layout)
        r_wall, r_cpu = clock.ratio(f"{layout} render on", f"{layout} render off")
        s_wall, s_cpu = clock.ratio(f"{layout} scene on", f"{layout} scene off")
        renders = n * reps * 2
        rows.append((layout,
                     clock.cpu[f"{layout} render off"] / renders * 1000,
                     clock.cpu[f"{layout} render on"] / renders * 1000,
                     r_wall, r_cpu,
                     clock.cpu[f"{layout} scene off"] / n * 1000,
                     clock.cpu[f"{layout} scene on"] / n * 1000,
                     s_wall, s_cpu))
        if args.egl:
            egl_notes.append((layout, egl_vs_tiny(base, n, clock, f"{layout} egl")))
    sim.close()
    print(f"{'layout':<8}{'render off':>11}{'render on':>10}{'ratio wall':>11}{'ratio cpu':>10}"
          f"{'scene off':>11}{'scene on':>10}{'ratio wall':>11}{'ratio cpu':>10}")
    print(f"{'':<8}{'ms (cpu)':>11}{'ms (cpu)':>10}{'':>11}{'':>10}{'ms (cpu)':>11}{'ms (cpu)':>10}")
    for row in rows:
        print(f"{row[0]:<8}{row[1]:>11.1f}{row[2]:>10.1f}{row[3]:>11.2f}{row[4]:>10.2f}"
              f"{row[5]:>11.1f}{row[6]:>10.1f}{row[7]:>11.2f}{row[8]:>10.2f}")
    both = {k: sum(clock.cpu[f"{lay} {k}"] for lay in ("boxes", "room"))
            for k in ("render on", "render off", "scene on", "scene off")}
    render_ratio = both["render on"] / both["render off"]
    scene_ratio = both["scene on"] / both["scene off"]
    print(f"{'both':<8}{'':>11}{'':>10}{'':>11}{render_ratio:>10.2f}{'':>11}{'':>10}{'':>11}"
          f"{scene_ratio:>10.2f}")
    print(f"\nshadows cost {render_ratio:.2f}x the render time and {scene_ratio:.2f}x the whole "
          f"scene time (CPU time, boxes and room together)")
    print(f"  [{'ok' if render_ratio <= LIMIT else 'over'}] render time with shadows <= "
          f"{LIMIT}x: {render_ratio:.2f}x")
    print(f"  [{'ok' if scene_ratio <= LIMIT else 'over'}] whole scene time with shadows <= "
          f"{LIMIT}x: {scene_ratio:.2f}x")
    for layout, note in egl_notes:
        if note and note.startswith("EGL renders"):
            w, c = clock.ratio(f"{layout} egl scene egl", f"{layout} egl scene tiny")
            print(f"\n{layout}: whole scene with EGL / with TinyRenderer: {w:.2f}x wall, {c:.2f}x "
                  f"cpu ({note}; EGL takes a fresh client and plugin load a scene)")
        else:
            print(f"\n{layout}: {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
