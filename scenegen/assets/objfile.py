"""The little of the Wavefront OBJ/MTL formats the catalogue needs: vertices, mtllib, map_Kd;
and MuJoCo's binary .msh, for the models a package ships only in that form."""
from __future__ import annotations

import functools
import struct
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


@functools.lru_cache(maxsize=8)
def read_msh(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """MuJoCo's legacy .msh: int32 counts (vertices, normals, texcoords, faces), then float32
    positions, normals, texture coordinates and int32 faces."""
    data = Path(path).read_bytes()
    nv, nn, nt, nf = struct.unpack("<4i", data[:16])
    floats = np.frombuffer(data, dtype="<f4", count=3 * nv + 3 * nn + 2 * nt, offset=16)
    faces = np.frombuffer(data, dtype="<i4", count=3 * nf, offset=16 + 4 * len(floats))
    pos = floats[:3 * nv].reshape(-1, 3).astype(np.float64)
    normals = floats[3 * nv:3 * nv + 3 * nn].reshape(-1, 3).astype(np.float64)
    uv = floats[3 * (nv + nn):].reshape(-1, 2).astype(np.float64)
    return pos, normals, uv, faces.reshape(-1, 3)


def msh_to_obj(path: Path, mtllib: str, material: str) -> str:
    """The same mesh as OBJ text.  MuJoCo flips the texture's v when it reads an OBJ, so its
    .msh holds 1 - v (checked against a model shipped in both forms); it is flipped back."""
    pos, normals, uv, faces = read_msh(path)
    lines = [f"mtllib {mtllib}", f"usemtl {material}"]
    lines += [f"v {x:.6g} {y:.6g} {z:.6g}" for x, y, z in pos]
    lines += [f"vt {u:.6g} {1.0 - v:.6g}" for u, v in uv]
    lines += [f"vn {x:.5g} {y:.5g} {z:.5g}" for x, y, z in normals]
    has_uv, has_n = len(uv) == len(pos), len(normals) == len(pos)
    for a, b, c in faces + 1:
        corner = [f"{i}/{i if has_uv else ''}/{i if has_n else ''}".rstrip("/") for i in (a, b, c)]
        lines.append("f " + " ".join(corner))
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=8)
def read_stl(path: Path) -> np.ndarray:
    """Triangle corners (3 per face, unshared) of a binary STL: an 80-byte header, a uint32 face
    count, then per face a normal, three corners (float32) and a 2-byte attribute.  MyoSuite's
    object meshes are all binary; an ASCII STL (which starts "solid" and says "facet") is read
    too."""
    data = Path(path).read_bytes()
    if data[:5] == b"solid" and b"facet" in data[:512]:
        corners = [line.split()[1:4] for line in data.decode("ascii", "replace").splitlines()
                   if line.strip().startswith("vertex")]
        return np.array(corners, dtype=np.float64).reshape(-1, 3)
    (n,) = struct.unpack("<I", data[80:84])
    if len(data) < 84 + 50 * n:
        raise ValueError(f"{path}: binary STL says {n} faces but holds {(len(data) - 84) // 50}")
    rows = np.frombuffer(data, dtype=np.dtype([("normal", "<f4", 3), ("corners", "<f4", 9),
                                               ("attr", "<u2")]), count=n, offset=84)
    return rows["corners"].reshape(-1, 3).astype(np.float64)


def mesh_vertices_of(path: Path) -> np.ndarray:
    """Vertex positions of an OBJ, a .msh or an STL file."""
    name = str(path).lower()
    if name.endswith(".msh"):
        return read_msh(Path(path))[0]
    return read_stl(Path(path)) if name.endswith(".stl") else obj_vertices(path)
