"""Run the generator over a folder: parallel workers, resume, shards, crash-safe writes.

Write order per scene: image and mask (each atomically), then one line appended to
``scenes.jsonl``.  A kill at any moment therefore loses at most the scenes in flight; on the next
run a torn last line is cut, records whose image is missing are dropped, and only the missing
scenes are made.  When the run ends, ``scenes.jsonl`` is rewritten atomically in index order, so
the same config gives byte-identical output whatever the worker count, order or interruptions.
"""
from __future__ import annotations

import io
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from . import __version__, catalogue, dataset
from .config import ConfigError, GenConfig, RunOptions, from_manifest
from .dataset import Dataset, DatasetError, JsonlAppender, atomic_write_bytes
from .scene import build_scene, scene_id
from .worlds import get_world


class SceneFailed(RuntimeError):
    """A scene raised inside a worker; carries which scene, so it can be reproduced alone."""


@dataclass
class Summary:
    out: Path
    scenes: int
    made: int
    seconds: float
    splits: dict
    objects: int

    def __str__(self) -> str:
        rate = self.made / self.seconds if self.seconds > 0 else float("nan")
        split = " / ".join(f"{v} {k}" for k, v in self.splits.items())
        return (f"{self.scenes} scenes ({split}), {self.objects} candidate objects in {self.out}/; "
                f"made {self.made} in {self.seconds:.1f} s ({rate:.2f} scenes/s)")


def png_bytes(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    # Level 1: a third of level 6's encoding time; flat synthetic renders still compress well.
    Image.fromarray(array).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


# --------------------------------------------------------------------------- worker side

_STATE: dict = {}


def _init_worker(cfg: GenConfig, out: str, previews: bool, renderer: str = "tiny",
                 pooled: bool = False) -> None:
    from .sim import Sim
    if pooled and renderer == "egl":  # the plugin says goodbye on stdout when a worker ends
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    _STATE.update(cfg=cfg, out=Path(out), previews=previews, sim=Sim(renderer))


def make_scene(index: int) -> dict:
    """Build, render and write one scene's files; return its record (not yet appended)."""
    cfg, out = _STATE["cfg"], _STATE["out"]
    try:
        record, rgb, mask = build_scene(_STATE["sim"], cfg, index)
        atomic_write_bytes(out / record["image"], png_bytes(rgb))
        atomic_write_bytes(out / record["mask"], png_bytes(mask))
        if _STATE["previews"]:
            from .preview import write_preview
            write_preview(out, record)
    except Exception as e:
        from .scene import scene_seed
        raise SceneFailed(f"scene {scene_id(index)} (index {index}, seed "
                          f"{scene_seed(cfg.seed, index)}) failed: {type(e).__name__}: {e}") from e
    return record


# --------------------------------------------------------------------------- folder state

def _existing(out: Path, cfg: GenConfig, shard, renderer: str = "tiny") -> dict[int, dict]:
    """Complete scenes already in ``out`` (after repairing a torn tail); checks compatibility."""
    manifest_path = out / dataset.MANIFEST
    scenes_path = out / dataset.SCENES
    if not manifest_path.exists():
        stray = [p.name for p in out.iterdir() if not p.name.startswith(".")] if out.exists() else []
        if stray:
            raise ConfigError(f"{out} is not empty and holds no {dataset.MANIFEST} (found "
                              f"{', '.join(sorted(stray)[:5])}); choose an empty or new --out")
        return {}
    manifest = dataset.read_manifest(out)
    old = from_manifest(manifest["config"])
    # The renderer setting may differ (auto vs tiny) as long as the renderer it resolves to does.
    diffs = [k for k, v in old.to_dict().items()
             if k not in ("scenes", "renderer") and v != cfg.to_dict()[k]]
    diffs.sort(key=lambda k: k != "world")  # a world's other defaults follow from it: name it
    if diffs:
        k = diffs[0]
        raise ConfigError(f"{out} was generated with {k}={old.to_dict()[k]!r}, this run asks "
                          f"for {k}={cfg.to_dict()[k]!r}; resume with the same settings or use "
                          f"another --out")
    old_renderer = rendered_with(manifest)
    if old_renderer != renderer:
        raise ConfigError(f"{out} was rendered with renderer {old_renderer}, this run renders "
                          f"with {renderer}; resume with --renderer {old_renderer} or use "
                          f"another --out")
    old_shard = tuple(manifest["shard"]) if manifest.get("shard") else None
    if old_shard != shard:
        raise ConfigError(f"{out} holds shard {_shard_text(old_shard)}, this run asks for "
                          f"{_shard_text(shard)}")
    if not scenes_path.exists():
        return {}
    if dataset.repair_torn_tail(scenes_path):
        print(f"scenegen: cut an incomplete last line from {scenes_path} (a run was killed "
              f"while writing it); that scene is made again", file=sys.stderr)
    records = dataset.read_jsonl(scenes_path, "scene")
    kept = {r["index"]: r for r in records
            if (out / r["image"]).exists() and (out / r["mask"]).exists()}
    too_many = [i for i in kept if i >= cfg.scenes]
    if too_many:
        raise ConfigError(f"{out} already holds scene index {max(too_many)}, more than the "
                          f"{cfg.scenes} scenes asked for; ask for at least {max(too_many) + 1}")
    if len(kept) != len(records):
        Dataset(out).write_scenes(sorted(kept.values(), key=lambda r: r["index"]))
    return kept


def rendered_with(manifest: dict) -> str:
    """The renderer that drew a dataset: its manifest's ``render``; tiny before that existed."""
    return (manifest.get("render") or {}).get("renderer", "tiny")


def _remove_stale_temporaries(out: Path) -> None:
    """Half-written files a killed run left (atomic writes go through ``.<name>.<random>.tmp``);
    the files they were to replace are remade or kept whole, so they hold nothing of value."""
    for folder in (out, out / "images", out / "masks", out / "previews"):
        if folder.is_dir():
            for tmp in folder.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)


def _shard_text(shard) -> str:
    return "none" if shard is None else f"{shard[0]}/{shard[1]}"


def build_manifest(cfg: GenConfig, name: str, records: list[dict], complete: bool,
                   shard=None, created: str | None = None, render: dict | None = None) -> dict:
    """The manifest; ``render`` (``RenderChoice.to_record()``) says which renderer drew it."""
    world = get_world(cfg.world)
    info = world.catalogue_info()
    splits = {s: 0 for s in dataset.SPLITS}
    layouts: dict[str, int] = {}
    for r in records:
        splits[r["split"]] += 1
        layouts[r["layout"]] = layouts.get(r["layout"], 0) + 1
    return {
        "format_version": dataset.FORMAT_VERSION,
        "name": name,
        "created": created or datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "generator": {"name": "scenegen", "version": __version__},
        "config": cfg.to_dict(),
        "base_seed": cfg.seed,
        "shard": list(shard) if shard else None,
        "complete": complete,
        "counts": {"scenes": len(records),
                   "objects": sum(len(r["objects"]) for r in records),
                   "occluded": sum(len(r["occluded"]) for r in records),
                   "layouts": dict(sorted(layouts.items()))},
        "world": {"name": world.name, "summary": world.summary, "catalogue": info},
        **({"render": render} if render is not None else {}),
        "vocabularies": {"categories": list(info["category_ids"]),
                         "category_ids": dict(info["category_ids"]),
                         "colors": list(catalogue.PALETTE), "sizes": list(catalogue.SIZES),
                         "sources": sorted({s["name"] for r in records for s in r["sources"]})},
        "splits": splits,
    }


# --------------------------------------------------------------------------- the run

def generate(cfg: GenConfig, opts: RunOptions, progress: bool = True,
             render=None, announce=None) -> Summary:
    """Make (or resume) the dataset.  ``render``: a ``sim.RenderChoice`` already made; None
    chooses from ``cfg.renderer`` here.  ``announce(render)`` is called once the folder is
    accepted, before the first scene (the CLI says the renderer there)."""
    from .sim import choose_renderer
    out = Path(opts.out)
    start = time.perf_counter()
    render = render or choose_renderer(cfg.renderer, cfg.world)
    existing = _existing(out, cfg, opts.shard, render.renderer)
    _remove_stale_temporaries(out)
    if announce is not None:
        announce(render)
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "masks").mkdir(exist_ok=True)
    name = opts.name or out.resolve().name
    shard = opts.shard
    wanted = [i for i in range(cfg.scenes) if shard is None or i % shard[1] == shard[0]]
    todo = [i for i in wanted if i not in existing]
    ds = Dataset(out)
    created = None
    if (out / dataset.MANIFEST).exists():
        created = ds.manifest["created"]
    ds.write_manifest(build_manifest(cfg, name, list(existing.values()), False, shard, created,
                                     render.to_record()))
    workers = opts.workers or os.cpu_count() or 1
    workers = max(1, min(workers, len(todo))) if todo else 1
    made = 0
    with JsonlAppender(out / dataset.SCENES, "scene") as log, \
            tqdm(total=len(wanted), initial=len(wanted) - len(todo), unit="scene",
                 desc="scenegen", disable=not progress, dynamic_ncols=True) as bar:
        for record in _records(todo, cfg, out, workers, opts.previews, render.renderer):
            log.append(record)
            made += 1
            bar.update()
    records = sorted(dataset.read_jsonl(out / dataset.SCENES, "scene"), key=lambda r: r["index"])
    ds.write_scenes(records)
    if opts.previews:
        from .preview import write_preview
        for r in records:
            if not (out / "previews" / f"{r['scene_id']}.png").exists():
                write_preview(out, r)
    complete = len(records) == len(wanted)
    ds.write_manifest(build_manifest(cfg, name, records, complete, shard, created,
                                     render.to_record()))
    return Summary(out, len(records), made, time.perf_counter() - start,
                   {s: sum(r["split"] == s for r in records) for s in dataset.SPLITS},
                   sum(len(r["objects"]) for r in records))


def _records(todo: list[int], cfg: GenConfig, out: Path, workers: int, previews: bool,
             renderer: str = "tiny"):
    if not todo:
        return
    if workers == 1:  # in-process: no pickling, and a debugger sees the scene code
        _init_worker(cfg, str(out), previews, renderer)
        try:
            for i in todo:
                yield make_scene(i)
        finally:
            _STATE.pop("sim").close()
        return
    # EGL (Mesa's or a GPU driver's threads) does not survive a fork of a process that used it.
    fork = sys.platform.startswith("linux") and renderer != "egl"
    ctx = mp.get_context("fork" if fork else "spawn")
    pool = ctx.Pool(workers, initializer=_init_worker,
                    initargs=(cfg, str(out), previews, renderer, True))
    try:
        yield from pool.imap_unordered(make_scene, todo, chunksize=1)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


__all__ = ["generate", "build_manifest", "Summary", "SceneFailed", "DatasetError"]
