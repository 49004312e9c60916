"""The little of the Wavefront OBJ/MTL formats the catalogue needs: vertices, mtllib, map_Kd."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..catalogue import mesh_vertices


def obj_vertices(path: Path) -> np.ndarray:
    """(N, 3) vertex positions; parsed once per process (catalogue.mesh_vertices' cache)."""
    return mesh_vertices(str(Path(path).resolve()))


def obj_mtllib(path: Path) -> str | None:
    """The material library an OBJ names, relative to the OBJ's folder (None if it names none)."""
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith("mtllib "):
                return line.split(None, 1)[1].strip()
    return None


def mtl_textures(path: Path) -> list[str]:
    """The diffuse texture files (map_Kd) an MTL file names, in order."""
    if not Path(path).exists():
        return []
    with open(path, encoding="utf-8", errors="replace") as f:
        return [line.split(None, 1)[1].strip() for line in f if line.strip().startswith("map_Kd ")]


def obj_materials(path: Path) -> list[str]:
    """The material names an OBJ's faces use (usemtl), in first-use order."""
    names: list[str] = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith("usemtl "):
                name = line.split(None, 1)[1].strip()
                if name not in names:
                    names.append(name)
    return names


def material_library(names: list[str], texture: str | None) -> str:
    """An MTL defining every material in ``names`` as plain white with ``texture`` (or none).

    Written fresh instead of edited: several packaged OBJs name an .mtl that is not shipped,
    or one that belongs to another model, and the XML, not the .mtl, says which texture a
    model uses.  PyBullet's TinyRenderer takes a mesh's texture from its .mtl and caches it by
    file for the life of the process (p.loadTexture decodes it again on every scene).
    """
    out = []
    for name in names:
        out += [f"newmtl {name}", "Ka 1 1 1", "Kd 1 1 1", "Ks 0 0 0", "d 1", "illum 1"]
        if texture:
            out.append(f"map_Kd {texture}")
    return "\n".join(out) + "\n"
