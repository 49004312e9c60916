"""Where a scene's time goes, for world v2's two body forms: chains of links against compound
rigid bodies (scenegen/bodies.py).  Both are measured in this run, on the same scenes.

    python benchmarks/profile_scenegen.py                 # 30 boxes scenes of 30 objects, both forms
    python benchmarks/profile_scenegen.py --layout room --scenes 20

One process, no PNG encoding or files: the PyBullet calls that dominate a scene (physics steps,
the render, body creation) and everything else, in seconds a scene, with how the scenes settled.
"""
from __future__ import annotations

import argparse
import cProfile
import dataclasses
import pstats
import sys

import numpy as np

from scenegen import scene, worlds
from scenegen.config import GenConfig
from scenegen.sim import Sim

CALLS = ("stepSimulation", "getCameraImage", "createMultiBody")


def profile(cfg: GenConfig, compound: bool, n: int) -> dict:
    saved = worlds.WORLDS[cfg.world]
    worlds.WORLDS[cfg.world] = dataclasses.replace(saved, compound_bodies=compound)
    sim = Sim()
    try:
        scene.build_scene(sim, cfg, n)  # warm-up: first loads of meshes and textures
        prof, steps, rest, kept = cProfile.Profile(), [], [], 0
        prof.enable()
        for i in range(n):
            rec, _rgb, _mask = scene.build_scene(sim, cfg, i)
            steps.append(rec["sim"]["settle_steps"])
            rest.append(rec["sim"]["at_rest"])
            kept += len(rec["objects"])
        prof.disable()
    finally:
        sim.close()
        worlds.WORLDS[cfg.world] = saved
    stats = pstats.Stats(prof)
    by_call = {name: sum(v[2] for k, v in stats.stats.items()
                         if k[2] == f"<built-in method pybullet.{name}>") for name in CALLS}
    total = stats.total_tt
    return {"total": total / n, **{k: v / n for k, v in by_call.items()},
            "other": (total - sum(by_call.values())) / n, "steps": float(np.mean(steps)),
            "at_rest": float(np.mean(rest)), "objects": kept / n}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=30, help="scenes per body form (default 30)")
    ap.add_argument("--layout", default="boxes", choices=["boxes", "room"],
                    help="layout of every scene (default boxes)")
    ap.add_argument("--objects", type=int, default=30,
                    help="objects per boxes scene (default 30; rooms keep their world's range)")
    ap.add_argument("--world", default="v2", choices=[w for w in worlds.WORLDS if w != "v1"],
                    help="the world (default v2)")
    args = ap.parse_args()
    if args.scenes < 1 or args.objects < 1:
        ap.error("--scenes and --objects must be at least 1")
    cfg = GenConfig(scenes=args.scenes, layout=args.layout, width=640, height=480,
                    box_objects=(args.objects, args.objects), world=args.world)
    rows = {"links": profile(cfg, False, args.scenes), "compound": profile(cfg, True, args.scenes)}
    print(f"world {args.world}, {args.scenes} {args.layout} scenes at 640x480"
          + (f", {args.objects} objects" if args.layout == "boxes" else "") + "; seconds a scene\n")
    keys = ["total", *CALLS, "other"]
    print(f"{'bodies':<10}" + "".join(f"{k:>16}" for k in keys)
          + f"{'steps':>8}{'at rest':>9}{'objects':>9}")
    for name, r in rows.items():
        print(f"{name:<10}" + "".join(f"{r[k]:>16.3f}" for k in keys)
              + f"{r['steps']:>8.0f}{r['at_rest']:>9.0%}{r['objects']:>9.1f}")
    base, new = rows["links"], rows["compound"]
    print(f"\ncompound against links: {new['total'] / base['total']:.2f} x the scene time, "
          f"{new['stepSimulation'] / base['stepSimulation']:.2f} x the physics time, "
          f"{new['stepSimulation'] / new['steps'] * 1e3:.2f} against "
          f"{base['stepSimulation'] / base['steps'] * 1e3:.2f} ms a physics step")
    return 0


if __name__ == "__main__":
    sys.exit(main())
