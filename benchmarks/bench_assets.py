"""What world v2's mesh models cost against procedural objects, measured in this run.

    python benchmarks/bench_assets.py            # writes nothing; prints the figures
    python benchmarks/bench_assets.py --out benchmarks/results/assets-catalogue-cost.txt

1. Creating one body: the first of a model in a fresh process (the OBJ parse and texture
   decode PyBullet then caches) and again after p.resetSimulation, for three models (a
   one-part bottle with a 2048-pixel texture, a plate whose packaged texture is 4096 pixels, a
   two-part moka pot), each built two ways: as sampling builds it (the prepared copy: texture
   named in its .mtl and shrunk to 1024 pixels) and the naive way (the package's own files,
   the XML's texture applied with p.loadTexture on every body).
2. A scene of 20 objects in a boxes-like top view (1.6 m, 26 degrees, 640 x 480 TinyRenderer):
   build, 240 physics steps, render; 20 mesh models against 20 procedural objects of world v2,
   and against 20 of world v1's.  "Cold": the models' first bodies in the process (a worker's
   first scenes); "warm": after each model was built once (PyBullet keeps the parsed mesh and
   texture for the life of the process).  Each process runs one measurement so caches do not
   leak between them, and every figure is the median of several scenes.
3. The generator itself (``scenegen --world v2``, boxes layout, one process), with world v1's
   catalogue and with this one, including placement, settling, labels and PNG files.
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

MODELS = ("libero:stable_hope_objects/ketchup", "libero:stable_scanned_objects/plate",
          "libero:turbosquid_objects/moka_pot")


def _child_create(model_id: str, way: str) -> dict:
    from scenegen._pybullet import pybullet as p
    from scenegen.assets import catalogue, library
    from scenegen.bodies import create_body
    model = next(m for m in library.available() if m.id == model_id)
    parts = catalogue.mesh_parts(model, 0.15)
    library.prepared_parts(model_id)  # the copy exists before timing (made once per machine)
    if way == "naive":
        import dataclasses
        folder = library.model_dir(model)
        parts = [dataclasses.replace(pt, mesh=str(folder / mp["mesh"]),
                                     texture=str(folder / mp["texture"]) if mp["texture"] else None)
                 for pt, mp in zip(parts, model.parts)]
    cid = p.connect(p.DIRECT)
    times = []
    for _ in range(4):
        p.resetSimulation(physicsClientId=cid)
        t0 = time.perf_counter()
        create_body(cid, parts, 0.3, (0, 0, 0.1))
        times.append(time.perf_counter() - t0)
    return {"first_ms": times[0] * 1e3, "again_ms": statistics.median(times[1:]) * 1e3}


def _grid(n: int) -> list[tuple[float, float]]:
    return [(-0.3 + 0.15 * (i % 5), -0.2 + 0.135 * (i // 5)) for i in range(n)]


def _child_scene(kind: str, scenes: int) -> dict:
    from scenegen._pybullet import pybullet as p
    from scenegen import catalogue as v1
    from scenegen.assets import catalogue
    from scenegen.bodies import box_part, create_body
    cats = catalogue.world_categories()
    mesh_cats = tuple(n for n, c in cats.items() if any(m.mesh is not None for m in c.models))
    proc_cats = tuple(n for n, c in cats.items() if all(m.mesh is None for m in c.models))
    cid = p.connect(p.DIRECT)
    view = p.computeViewMatrix([0, 0, 1.6], [0, 0, 0], [0, 1, 0])
    proj = p.computeProjectionMatrixFOV(26, 640 / 480, 0.05, 8.0)
    if kind == "mesh":  # steady state: every model built once, as after a worker's first scenes
        for m in catalogue.library.available():
            create_body(cid, catalogue.mesh_parts(m, 0.1), 0.1, (0, 0, 0))
            p.resetSimulation(physicsClientId=cid)
    kind, rows = kind.replace("-cold", ""), []
    for s in range(scenes + 1):  # scene 0 warms PyBullet's caches and is not counted
        rng = np.random.default_rng(s)
        specs = []
        while len(specs) < 20:
            if kind == "v1":
                specs.append(v1.sample_object(rng, max_length=0.13))
                continue
            spec = catalogue.sample_object(rng, max_length=0.13,
                                           categories=mesh_cats if kind == "mesh" else proc_cats)
            if (spec.model.startswith(("libero:", "myosuite:", "pybullet_data:"))) == (kind == "mesh"):
                specs.append(spec)
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        t0 = time.perf_counter()
        create_body(cid, [box_part((0.5, 0.4, 0.01), (0.6, 0.6, 0.6, 1))], 0.0, (0, 0, -0.01))
        for spec, (x, y) in zip(specs, _grid(20)):
            create_body(cid, spec.parts, spec.mass, (x, y, max(spec.extent) / 2 + 0.005))
        t1 = time.perf_counter()
        for _ in range(240):
            p.stepSimulation(physicsClientId=cid)
        t2 = time.perf_counter()
        p.getCameraImage(640, 480, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
        t3 = time.perf_counter()
        if s:
            rows.append((t1 - t0, t2 - t1, t3 - t2))
    med = [statistics.median(r[i] for r in rows) * 1e3 for i in range(3)]
    return {"build_ms": med[0], "physics_ms": med[1], "render_ms": med[2], "scenes": scenes}


_GENERATE = """
import dataclasses, json, shutil, sys, tempfile, time
import scenegen.worlds as w
w.WORLDS["v2"] = dataclasses.replace(w.WORLDS["v2"], catalogue=sys.argv[1])
from scenegen.cli import main
out = tempfile.mkdtemp()
warm = ["--world", "v2", "--layout", "boxes", "--workers", "1", "--quiet"]
main([*warm, "--scenes", "2", "--out", out + "/warm"])  # the prepared copies exist already
t = time.perf_counter()
main([*warm, "--scenes", sys.argv[2], "--out", out + "/run"])
print(json.dumps({"seconds": time.perf_counter() - t}))
shutil.rmtree(out)
"""


def _generate(catalogue: str, scenes: int) -> float:
    """Seconds for ``scenegen --world v2`` to make ``scenes`` boxes scenes in one process with
    the given catalogue module (swapped in, whatever --world v2 uses by default)."""
    out = subprocess.run([sys.executable, "-c", _GENERATE, catalogue, str(scenes)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["seconds"]


def _run(args: list[str]) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="also write the report to this file")
    ap.add_argument("--scenes", type=int, default=5, help="scenes per process in part 2")
    ap.add_argument("--generator-scenes", type=int, default=30, help="scenes per run in part 3")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds in parts 2 and 3")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        what, *rest = args.child
        res = _child_create(*rest) if what == "create" else _child_scene(rest[0], int(rest[1]))
        print(json.dumps(res))
        return 0
    from scenegen.assets.catalogue import describe
    lines = [f"# {describe()}", f"# python {platform.python_version()}, "
             f"{platform.machine()}, {len(__import__('os').sched_getaffinity(0))} cores; "
             "TinyRenderer 640 x 480; medians", "",
             "1. Creating one body (ms): first in a fresh process / again after resetSimulation"]
    for model in MODELS:
        prep, naive = _run(["create", model, "prepared"]), _run(["create", model, "naive"])
        lines.append(f"   {model.split('/')[-1]:12s} prepared copy {prep['first_ms']:7.1f} / "
                     f"{prep['again_ms']:6.1f}    package files + loadTexture "
                     f"{naive['first_ms']:7.1f} / {naive['again_ms']:6.1f}")
    # The machine may be shared: rounds alternate the kinds, so a busy minute hits them all.
    kinds = (("procedural", "world v2 procedural"), ("v1", "world v1 objects"),
             ("mesh-cold", "v2 meshes, cold"), ("mesh", "v2 meshes, warm"))
    runs: dict[str, list[dict]] = {k: [] for k, _ in kinds}
    for _ in range(args.rounds):
        for kind, _ in kinds:
            runs[kind].append(_run(["scene", kind, str(args.scenes)]))
    lines += ["", f"2. A 20-object scene, median over {args.rounds} rounds of {args.scenes} scenes "
              "(ms): build / 240 physics steps / render / total"]
    base = None
    for kind, label in kinds:
        r = {k: statistics.median(x[k] for x in runs[kind]) for k in ("build_ms", "physics_ms",
                                                                       "render_ms")}
        total = r["build_ms"] + r["physics_ms"] + r["render_ms"]
        base = base or total
        lines.append(f"   {label:22s} {r['build_ms']:7.1f} / {r['physics_ms']:7.1f} / "
                     f"{r['render_ms']:7.1f} / {total:7.1f}   x{total / base:.2f} of procedural")
    n = args.generator_scenes
    lines += ["", f"3. The generator, {n} boxes scenes at 640 x 480 in one process (a fresh process "
              f"each, so each pays its models' first loads once), median of {args.rounds} rounds"]
    cats = (("scenegen.catalogue", "world v1's catalogue"),
            ("scenegen.assets.catalogue", "world v2's catalogue"))
    secs: dict[str, list[float]] = {m: [] for m, _ in cats}
    for _ in range(args.rounds):
        for module, _ in cats:
            secs[module].append(_generate(module, n))
    base = None
    for module, label in cats:
        sec = statistics.median(secs[module])
        base = base or sec
        lines.append(f"   {label:22s} {sec:6.1f} s = {n / sec:.2f} scenes/s per process   "
                     f"x{sec / base:.2f}")
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
