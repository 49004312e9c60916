"""Join shard folders made with ``--shard K/N`` into one dataset equal to a single run."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from . import dataset
from .config import ConfigError, from_manifest
from .dataset import Dataset, DatasetError
from .generate import build_manifest, rendered_with


def merge(out: str | Path, shard_dirs: list[str | Path], name: str | None = None) -> Dataset:
    out = Path(out)
    if not shard_dirs:
        raise ConfigError("merge needs at least one shard folder")
    manifests = [dataset.read_manifest(d) for d in shard_dirs]
    first = manifests[0]
    cfg = from_manifest(first["config"])
    n = None
    seen_shards: dict[int, Path] = {}
    for d, m in zip(shard_dirs, manifests):
        if m["config"] != first["config"]:
            diff = next(k for k in m["config"] if m["config"][k] != first["config"].get(k))
            raise ConfigError(f"{d} was made with {diff}={m['config'][diff]!r}, {shard_dirs[0]} "
                              f"with {diff}={first['config'].get(diff)!r}: shards of different "
                              f"datasets cannot be merged")
        if rendered_with(m) != rendered_with(first):
            raise ConfigError(f"{d} was rendered with renderer {rendered_with(m)}, "
                              f"{shard_dirs[0]} with {rendered_with(first)}: shards of different "
                              f"renderers cannot be merged")
        if not m.get("shard"):
            raise ConfigError(f"{d} is not a shard (made without --shard)")
        k, nn = m["shard"]
        if n is None:
            n = nn
        if nn != n:
            raise ConfigError(f"{d} is shard {k}/{nn}, others are out of {n}")
        if k in seen_shards:
            raise ConfigError(f"{d} and {seen_shards[k]} are both shard {k}/{n}")
        if not m.get("complete"):
            raise ConfigError(f"{d} (shard {k}/{n}) is incomplete: rerun it to resume first")
        seen_shards[k] = Path(d)
    missing = sorted(set(range(n)) - set(seen_shards))
    if missing:
        raise ConfigError(f"shards {', '.join(f'{k}/{n}' for k in missing)} are missing")
    if out.exists() and any(out.iterdir()):
        raise ConfigError(f"merge output {out} must be a new or empty folder")
    records = []
    for k in sorted(seen_shards):
        src = seen_shards[k]
        for r in Dataset(src).scenes():
            records.append(r)
            for key in ("image", "mask"):
                _link_or_copy(src / r[key], out / r[key])
            prev = src / "previews" / f"{r['scene_id']}.png"
            if prev.exists():
                _link_or_copy(prev, out / "previews" / prev.name)
    records.sort(key=lambda r: r["index"])
    ids = [r["index"] for r in records]
    if len(set(ids)) != len(ids):
        raise DatasetError(out, "two shards hold the same scene: the shard folders overlap")
    ds = Dataset(_mkdir(out))
    ds.write_scenes(records)
    ds.write_manifest(build_manifest(cfg, name or out.resolve().name, records, True, None,
                                     first["created"], first.get("render")))
    return ds


def _mkdir(p: Path) -> Path:
    p.mkdir(parents=True, exist_ok=True)
    return p


def _link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)
