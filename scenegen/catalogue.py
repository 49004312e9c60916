"""The object catalogue: daily-object categories as pure data, sampled with an explicit rng.

An ``ObjectSpec`` says what to build (parts, colours, mass) and carries sample points of the
object's volume in its body frame, which the visible-fraction estimate projects into the image.
Nothing here imports PyBullet; ``bodies.py`` turns specs into bodies.

Mesh assets come from the ``pybullet_data`` package.  The broken assets of pybullet_data (docs/scenegen.md)
(``random_urdfs/168``, ``toys/concave_box.urdf``, ``torus_deform.urdf``) are never referenced.
Textures are removed at build time so that the colour word is what the image shows.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable
from pathlib import Path

import numpy as np

# Named palette: the colour words instructions may use, with the RGB the renderer gets.
PALETTE: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.12, 0.10), "orange": (0.96, 0.50, 0.10), "yellow": (0.95, 0.85, 0.15),
    "green": (0.20, 0.62, 0.25), "blue": (0.15, 0.35, 0.85), "purple": (0.50, 0.25, 0.70),
    "pink": (0.96, 0.55, 0.72), "brown": (0.50, 0.32, 0.18), "black": (0.09, 0.09, 0.09),
    "white": (0.95, 0.95, 0.93), "grey": (0.55, 0.55, 0.56),
}
SIZES = ("small", "medium", "large")
ALL_COLOURS = tuple(PALETTE)
# Upright meshes in pybullet_data are modelled y-up: rotate +90 degrees about x to make them z-up.
Y_UP = (math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))
ALONG_X = (0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4))  # cylinder axis z -> x
IDENTITY = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Part:
    """One rigid piece.  shape: box (half extents), cylinder (radius, length), sphere (radius,),
    or mesh (scale xyz).  ``offset``/``orn`` place the piece in the body frame."""

    shape: str
    dims: tuple[float, ...]
    rgba: tuple[float, float, float, float]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orn: tuple[float, float, float, float] = IDENTITY
    mesh: str | None = None  # visual mesh, relative to pybullet_data
    collision_mesh: str | None = None  # None with a mesh: box collision of half extents ``box``
    box: tuple[float, float, float] | None = None
    # None: drop any texture and show ``rgba`` (world v1).  "mtl": keep the texture the mesh's
    # .mtl names (PyBullet caches it per process).  Any other string: a PNG loaded for the part.
    texture: str | None = None


@dataclass
class ObjectSpec:
    category: str
    color: str
    size: str
    asset: str
    parts: list[Part]
    mass: float
    points: np.ndarray = field(repr=False)  # (N, 3) volume samples in the body frame
    corners: np.ndarray = field(repr=False)  # (M, 3) extreme points: their hull holds the object
    extent: tuple[float, float, float] = (0.0, 0.0, 0.0)  # axis-aligned size in the body frame
    # World v2 (scenegen.assets): every colour name the object shows (``color`` is the first),
    # the model it was built from, and its category's shape words.  World v1 leaves them empty.
    colors: tuple[str, ...] = ()
    model: str = ""
    shape_words: tuple[str, ...] = ()


@dataclass(frozen=True)
class Category:
    name: str
    colours: tuple[str, ...]
    length: tuple[float, float]  # longest dimension in metres, small..large
    build: Callable


def pybullet_data_path() -> Path:
    import pybullet_data
    return Path(pybullet_data.getDataPath())


@functools.lru_cache(maxsize=None)
def mesh_vertices(rel: str) -> np.ndarray:
    """Vertex positions of an OBJ file in pybullet_data, or at an absolute path (parsed once per
    machine: scenegen/cache.py); an STL (world v2's untextured asset meshes) gives its corners."""
    from . import cache
    if str(rel).lower().endswith(".stl"):
        from .assets.objfile import read_stl
        return read_stl(pybullet_data_path() / rel)
    return cache.derived_array(pybullet_data_path() / rel, "obj-vertices-v1", _parse_vertices)


def _parse_vertices(path: Path) -> np.ndarray:
    verts = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
    return np.asarray(verts, dtype=np.float64)


def _rotate(points: np.ndarray, q) -> np.ndarray:
    x, y, z, w = q
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return points @ r.T


def _rgba(rng: np.random.Generator, colour: str) -> tuple[float, float, float, float]:
    """The palette colour with a little per-instance jitter (never enough to change its name)."""
    base = np.array(PALETTE[colour])
    jitter = rng.uniform(-0.04, 0.04, 3)
    r, g, b = np.clip(base + jitter, 0.0, 1.0)
    return (float(r), float(g), float(b), 1.0)


def _volume_points(part: Part, rng: np.random.Generator, n: int) -> np.ndarray:
    if part.shape == "box":
        local = rng.uniform(-1, 1, (n, 3)) * np.array(part.dims)
    elif part.shape == "cylinder":
        r, length = part.dims
        ang = rng.uniform(0, 2 * math.pi, n)
        rad = r * np.sqrt(rng.uniform(0, 1, n))
        local = np.stack([rad * np.cos(ang), rad * np.sin(ang),
                          rng.uniform(-length / 2, length / 2, n)], axis=1)
    elif part.shape == "sphere":
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        local = v * part.dims[0] * np.cbrt(rng.uniform(0, 1, (n, 1)))
    else:
        verts = mesh_vertices(part.mesh) * np.array(part.dims)
        step = max(1, len(verts) // n)
        local = verts[::step][:n]
    return _rotate(local, part.orn) + np.array(part.offset)


def _corner_points(part: Part) -> np.ndarray:
    """Points whose convex hull contains the part: placement uses them to avoid overlap."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    if part.shape == "mesh" and part.box:
        return signs * np.array(part.box)  # already in the body frame, centred
    if part.shape == "box":
        local = signs * np.array(part.dims)
    elif part.shape == "cylinder":
        r, length = part.dims
        ang = np.linspace(0, 2 * math.pi, 12, endpoint=False)
        ring = np.stack([r / math.cos(math.pi / 12) * np.cos(ang),
                         r / math.cos(math.pi / 12) * np.sin(ang)], 1)
        local = np.concatenate([np.c_[ring, np.full(12, z)] for z in (-length / 2, length / 2)])
    elif part.shape == "sphere":
        local = signs * part.dims[0]
    else:
        local = mesh_vertices(part.mesh) * np.array(part.dims)
    return _rotate(local, part.orn) + np.array(part.offset)


def _part_volume(part: Part) -> float:
    if part.shape == "box":
        return 8 * math.prod(part.dims)
    if part.shape == "cylinder":
        return math.pi * part.dims[0] ** 2 * part.dims[1]
    if part.shape == "sphere":
        return 4 / 3 * math.pi * part.dims[0] ** 3
    return 8 * math.prod(part.box) if part.box else 1e-4


def _finish(cat: Category, colour: str, size: str, asset: str, parts: list[Part],
            rng: np.random.Generator, density: float = 400.0, n_points: int = 160) -> ObjectSpec:
    vols = [_part_volume(p) for p in parts]
    total = sum(vols)
    pts = np.concatenate([_volume_points(p, rng, max(12, int(n_points * v / total)))
                          for p, v in zip(parts, vols)])
    mass = float(np.clip(density * total, 0.02, 1.5))
    corners = np.concatenate([_corner_points(p) for p in parts])
    extent = tuple(float(x) for x in corners.max(0) - corners.min(0))
    return ObjectSpec(cat.name, colour, size, asset, parts, mass, pts, corners, extent)


# --------------------------------------------------------------------------- builders
# Each builder gets (category, rng, length, colour, rgba) and returns (asset, parts).

def _mesh(rel: str, up=IDENTITY, collision: str | None = None, box: bool = False,
          aspect: tuple[float, float, float] | None = None):
    """A pybullet_data mesh, re-centred on its bounding box and scaled to the sampled length."""

    def build(cat, rng, length, colour, rgba):
        verts = _rotate(mesh_vertices(rel), up)
        lo, hi = verts.min(0), verts.max(0)
        span = hi - lo
        scale = np.full(3, length / span.max())
        if aspect is not None:  # unit meshes (cube, jenga) stretched to a daily object's shape
            scale = length * np.array(aspect) / span
        centre_rot = (lo + hi) / 2 * scale
        # Vertex v maps to R(up) @ (scale_local * v) - centre; scaling commutes with R only for
        # uniform scale, so anisotropic scales are expressed in the rotated frame's axes.
        local_scale = tuple(float(s) for s in np.abs(_rotate(np.diag(scale), _inverse(up))).sum(0))
        half = tuple(float(x) for x in span * scale / 2)
        part = Part("mesh", local_scale, rgba, tuple(-float(c) for c in centre_rot), up, rel,
                    None if box else (collision or rel), half if box else None)
        return f"pybullet_data:{rel}", [part]

    return build


def _inverse(q):
    return (-q[0], -q[1], -q[2], q[3])


def _bottle(cat, rng, length, colour, rgba):
    r = length * rng.uniform(0.16, 0.22)
    body = length * 0.68
    neck = length * 0.2
    cap_colour = PALETTE[str(rng.choice(["white", "black", "red", "blue", "green"]))]
    z0 = -length / 2
    return "procedural:bottle", [
        Part("cylinder", (r, body), rgba, (0, 0, z0 + body / 2)),
        Part("cylinder", (r * 0.45, neck), rgba, (0, 0, z0 + body + neck / 2)),
        Part("cylinder", (r * 0.5, length * 0.12), (*cap_colour, 1.0),
             (0, 0, z0 + body + neck + length * 0.06)),
    ]


def _can(cat, rng, length, colour, rgba):
    r = length * rng.uniform(0.27, 0.36)
    grey = (0.75, 0.75, 0.77, 1.0)
    return "procedural:can", [  # a small lid, so that a standing can still shows its colour
        Part("cylinder", (r, length * 0.96), rgba, (0, 0, -length * 0.02)),
        Part("cylinder", (r * 0.6, length * 0.04), grey, (0, 0, length * 0.48)),
    ]


def _box(proportions, name, extra=None):
    def build(cat, rng, length, colour, rgba):
        p = np.array(proportions) * rng.uniform(0.85, 1.15, 3)
        half = tuple(float(x) for x in length * p / p.max() / 2)
        parts = [Part("box", half, rgba)]
        if extra:
            parts += extra(half, rng)
        return f"procedural:{name}", parts
    return build


def _sponge_layer(half, rng):
    scrub = PALETTE[str(rng.choice(["green", "yellow", "blue"]))]
    return [Part("box", (half[0], half[1], half[2] * 0.3), (*scrub, 1.0),
                 (0, 0, half[2] * 1.3))]


def _book_pages(half, rng):
    return [Part("box", (half[0] * 0.96, half[1] * 0.92, half[2] * 0.8),
                 (0.96, 0.95, 0.88, 1.0), (0, half[1] * 0.1, 0))]


def _tissue_slot(half, rng):
    return [Part("box", (half[0] * 0.6, half[1] * 0.25, 0.003), (0.97, 0.97, 0.97, 1.0),
                 (0, 0, half[2] + 0.003))]


def _remote_buttons(half, rng):
    rgb = PALETTE[str(rng.choice(["red", "grey", "white"]))]
    return [Part("box", (half[0] * 0.08, half[1] * 0.25, 0.003), (*rgb, 1.0),
                 (half[0] * x, 0, half[2] + 0.003)) for x in (-0.5, 0.0, 0.5)]


def _cup(cat, rng, length, colour, rgba):
    r = length * rng.uniform(0.38, 0.45)
    return "procedural:cup", [
        Part("cylinder", (r, length), rgba),
        Part("cylinder", (r * 1.08, length * 0.08), rgba, (0, 0, length * 0.46)),
    ]


def _capped_stick(name, radius_ratio, flat: bool):
    """A tube (flattened body, cap at one end) or a glue stick / marker (round body and cap)."""

    def build(cat, rng, length, colour, rgba):
        cap_rgb = PALETTE[str(rng.choice(["white", "black", "grey", colour]))]
        body_len = length * 0.8
        r = length * radius_ratio * rng.uniform(0.85, 1.15)
        if flat:
            body = Part("box", (body_len / 2, r * 1.4, r * 0.6), rgba, (-length * 0.1, 0, 0))
        else:
            body = Part("cylinder", (r, body_len), rgba, (-length * 0.1, 0, 0), ALONG_X)
        cap = Part("cylinder", (r * (0.7 if flat else 1.05), length * 0.2), (*cap_rgb, 1.0),
                   (length * 0.4, 0, 0), ALONG_X)
        return f"procedural:{name}", [body, cap]

    return build


def _ball(cat, rng, length, colour, rgba):
    return "procedural:ball", [Part("sphere", (length / 2,), rgba)]


CATEGORIES: dict[str, Category] = {c.name: c for c in [
    Category("mug", ("red", "blue", "white", "green", "yellow", "black"), (0.08, 0.13),
             _mesh("objects/mug.obj", collision="objects/mug_col.obj")),
    Category("duck", ("yellow", "orange", "red", "blue", "green", "pink"), (0.06, 0.11),
             _mesh("duck.obj", Y_UP, collision="duck_vhacd.obj")),
    Category("teddy_bear", ("brown", "white", "pink", "grey", "blue"), (0.09, 0.15),
             _mesh("teddy2_VHACD_CHs.obj", Y_UP)),
    Category("lego_brick", ("red", "blue", "yellow", "green", "white", "black"), (0.03, 0.06),
             _mesh("lego/lego.obj", Y_UP, box=True)),
    Category("jenga_block", ("brown", "red", "blue", "green", "yellow"), (0.07, 0.11),
             _mesh("jenga/jenga.obj", box=True, aspect=(1.0, 1 / 3, 0.2))),
    Category("domino", ("white", "black", "red", "blue"), (0.04, 0.06),
             _mesh("domino/domino.obj", box=True, aspect=(0.5, 0.12, 1.0))),
    Category("block", ALL_COLOURS, (0.03, 0.06), _mesh("cube.obj", box=True, aspect=(1, 1, 1))),
    Category("bottle", ("red", "blue", "green", "white", "orange", "purple"), (0.12, 0.2), _bottle),
    Category("can", ("red", "blue", "green", "yellow", "black", "white", "orange"), (0.08, 0.13),
             _can),
    Category("carton", ("white", "yellow", "orange", "blue", "green", "red"), (0.1, 0.18),
             _box((0.45, 0.45, 1.0), "carton")),
    Category("cup", ("white", "red", "blue", "green", "yellow", "pink"), (0.06, 0.1), _cup),
    Category("tube", ("white", "blue", "red", "green"), (0.1, 0.16),
             _capped_stick("tube", 0.12, flat=True)),
    Category("sponge", ("yellow", "green", "blue", "pink", "orange"), (0.07, 0.11),
             _box((1.0, 0.65, 0.3), "sponge", _sponge_layer)),
    Category("book", ("red", "blue", "green", "black", "brown", "purple", "orange"), (0.12, 0.2),
             _box((1.0, 0.72, 0.15), "book", _book_pages)),
    Category("ball", ("red", "blue", "yellow", "green", "orange", "pink", "white"), (0.04, 0.08),
             _ball),
    Category("glue_stick", ("purple", "white", "yellow", "red"), (0.07, 0.1),
             _capped_stick("glue_stick", 0.14, flat=False)),
    Category("marker", ("black", "red", "blue", "green"), (0.1, 0.14),
             _capped_stick("marker", 0.07, flat=False)),
    Category("tissue_box", ("white", "blue", "pink", "green", "yellow"), (0.13, 0.2),
             _box((1.0, 0.5, 0.42), "tissue_box", _tissue_slot)),
    Category("remote", ("black", "grey", "white"), (0.12, 0.18),
             _box((1.0, 0.3, 0.12), "remote", _remote_buttons)),
]}
CATEGORY_IDS = {name: i + 1 for i, name in enumerate(CATEGORIES)}  # COCO ids start at 1


def size_class(category: Category, length: float) -> str:
    """Thirds of the category's length range: sizes are relative within a category."""
    lo, hi = category.length
    t = (length - lo) / (hi - lo)
    return SIZES[min(2, int(t * 3))]


def sample_object(rng: np.random.Generator, max_length: float | None = None,
                  categories: tuple[str, ...] | None = None) -> ObjectSpec:
    names = categories or tuple(CATEGORIES)
    cat = CATEGORIES[str(rng.choice(names))]
    hi = cat.length[1] if max_length is None else min(cat.length[1], max_length)
    length = float(rng.uniform(cat.length[0], max(cat.length[0], hi)))
    colour = str(rng.choice(cat.colours))
    rgba = _rgba(rng, colour)
    asset, parts = cat.build(cat, rng, length, colour, rgba)
    return _finish(cat, colour, size_class(cat, length), asset, parts, rng)
