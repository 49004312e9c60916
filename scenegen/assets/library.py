"""The model table (models.json) and the installed packages' files behind it.

A model is available when every distribution that holds its files is installed at the version
the table was made from (``importlib.metadata``); nothing is ever downloaded.  Before a model is
first built, ``prepared_parts`` makes a small derived copy of it in a local cache folder (once
per machine, about 20 s for all models): the mesh is linked (or copied with a material named,
where it names none), its .mtl is written to name the texture the package's XML uses, and
textures over ``MAX_TEXTURE`` pixels a side are shrunk (an untextured STL is used where the
package put it).  Why: PyBullet caches a texture named by a .mtl for the life of the process
(p.loadTexture decodes it again on every scene), and a 4096-pixel texture costs 48 MB and tens
of milliseconds per body even when cached, for no visible gain in a 640 x 480 image where an
object covers a few thousand pixels.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from .. import cache
from .objfile import material_library, msh_to_obj, obj_materials, obj_mtllib

TABLE = Path(__file__).with_name("models.json")
MAX_TEXTURE = 512  # pixels on the longest side of a prepared texture
CACHE_VERSION = "3"  # bump when the preparation changes, so old copies are not reused


@dataclass(frozen=True)
class MeshModel:
    """One row of models.json (see docs/catalogue.md for the fields)."""

    id: str
    category: str
    source: str
    dist: str
    version: str
    requires: dict
    path: str
    licence: dict
    orientation: tuple[float, float, float, float]
    parts: tuple[dict, ...]
    centre: tuple[float, float, float]
    extent: tuple[float, float, float]
    geometry_key: str
    look_key: str
    tint: bool = False  # drawn in one of its category's colours (sources.toml)

    @property
    def native_length(self) -> float:
        return max(self.extent)


@functools.lru_cache(maxsize=1)
def table() -> tuple[MeshModel, ...]:
    rows = json.loads(TABLE.read_text(encoding="utf-8"))["models"]
    return tuple(MeshModel(r["id"], r["category"], r["source"], r["dist"], r["version"],
                           r["requires"], r["path"], r["licence"], tuple(r["orientation"]),
                           tuple(r["parts"]), tuple(r["centre"]), tuple(r["extent"]),
                           r["geometry_key"], r["look_key"], r.get("tint", False)) for r in rows)


def _installed(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def available() -> tuple[MeshModel, ...]:
    """The models whose distributions are installed at the table's versions, in table order."""
    return tuple(m for m in table()
                 if all(_installed(d) == v for d, v in m.requires.items()) and model_dir(m).is_dir())


def packages_used(models=None) -> dict[str, str]:
    """distribution -> version for every distribution that provides one of ``models``
    (default: the available models)."""
    models = available() if models is None else models
    return dict(sorted({d: v for m in models for d, v in m.requires.items()}.items()))


def model_dir(model: MeshModel) -> Path:
    return Path(metadata.distribution(model.dist).locate_file(model.path))


@functools.lru_cache(maxsize=1)
def cache_root() -> Path:
    """$FETCHLAB_ASSET_CACHE, else $XDG_CACHE_HOME/fetchlab/assets, else ~/.cache/fetchlab/assets;
    the system's temporary folder where that cannot be written (a read-only home)."""
    env = os.environ.get("FETCHLAB_ASSET_CACHE")
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    root = Path(env) if env else Path(base) / "fetchlab" / "assets"
    try:
        root.mkdir(parents=True, exist_ok=True)
        return root
    except OSError:
        return Path(tempfile.gettempdir()) / "fetchlab-assets"


def _atomic_write(path: Path, data: bytes) -> None:
    cache.atomic_write(path, lambda tmp: tmp.write_bytes(data))


def _shrunk_png(src: Path) -> bytes:
    from PIL import Image  # pillow is a core dependency; imported here to keep imports light
    import io
    with Image.open(src) as im:
        im = im.convert("RGBA" if im.mode in ("RGBA", "LA", "P") else "RGB")
        if max(im.size) > MAX_TEXTURE:
            k = MAX_TEXTURE / max(im.size)
            im = im.resize((max(1, round(im.width * k)), max(1, round(im.height * k))),
                           Image.Resampling.LANCZOS)
        buf = io.BytesIO()
        im.save(buf, format="PNG")
        return buf.getvalue()


def _prepare_part(model: MeshModel, index: int, part: dict) -> Path:
    src_obj = model_dir(model) / part["mesh"]
    if src_obj.suffix == ".stl":  # untextured: PyBullet reads the package's STL as it is
        return src_obj
    key = hashlib.sha256(f"{CACHE_VERSION}|{model.id}|{model.look_key}|{index}".encode()).hexdigest()[:20]
    out = cache_root() / key
    obj = out / Path(part["mesh"]).with_suffix(".obj").name
    if obj.exists():
        return obj
    out.mkdir(parents=True, exist_ok=True)
    texture = None
    if part["texture"]:
        texture = "texture.png"
        _atomic_write(out / texture, _shrunk_png(model_dir(model) / part["texture"]))
    if src_obj.suffix == ".msh":  # shipped only as MuJoCo's binary mesh: an OBJ copy of it
        _atomic_write(out / "fetchlab.mtl", material_library(["fetchlab"], texture).encode())
        _atomic_write(obj, msh_to_obj(src_obj, "fetchlab.mtl", "fetchlab").encode())
        return obj
    text = src_obj.read_text(encoding="utf-8", errors="replace")
    lib, names = obj_mtllib(src_obj), obj_materials(src_obj)
    if lib and names:  # the mesh names its materials: link it, supply the library it names
        _atomic_write(out / lib, material_library(names, texture).encode())
        _link(src_obj, obj)
        return obj
    # No material at all: a copy that names one (the faces follow the first usemtl).
    _atomic_write(out / "fetchlab.mtl", material_library(["fetchlab"], texture).encode())
    body = [line for line in text.splitlines() if not line.startswith(("mtllib ", "usemtl "))]
    _atomic_write(obj, "\n".join(["mtllib fetchlab.mtl", "usemtl fetchlab", *body, ""]).encode())
    return obj


def _link(src: Path, dst: Path) -> None:
    """A symbolic link to the package's mesh (a copy where links are not allowed)."""
    tmp = dst.with_name(f".tmp-{os.getpid()}-{dst.name}")
    try:
        tmp.unlink(missing_ok=True)
        os.symlink(src, tmp)
        os.replace(tmp, dst)
    except OSError:
        _atomic_write(dst, src.read_bytes())


@functools.lru_cache(maxsize=None)
def prepared_parts(model_id: str) -> tuple[Path, ...]:
    """Absolute paths of the prepared OBJ of each part of a model (made on first use)."""
    model = next(m for m in available() if m.id == model_id)
    return tuple(_prepare_part(model, i, part) for i, part in enumerate(model.parts))
