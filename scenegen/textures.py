"""Floor, wall and furniture textures for world v2, drawn by numpy from fixed seeds.

Each texture is one tile that repeats seamlessly (its noise wraps), ``UNIT`` metres on a side.
A PyBullet box maps only part of a texture onto each face (a cube atlas), so floors and walls are
drawn on a subdivided plane mesh whose UVs repeat the tile; the subdivision keeps TinyRenderer's
affine texture interpolation from bending the pattern.  Images and meshes are pure functions of
their names, written once to a cache folder (``$FETCHLAB_CACHE`` or ``~/.cache/fetchlab``), so a
scene is reproducible without shipping binaries.  The renderer multiplies a texture by the body's
RGBA, which tints it: the luminance patterns here are grey.
"""
from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np

from . import cache

SIZE = 256  # pixels a tile: 320 a metre for the 0.8 m planks, finer than the camera resolves
VERSION = 1  # bump when any image or mesh below changes: the cache file names carry it
UNIT = {"planks": 0.8, "dark planks": 1.0, "tiles": 0.6, "large tiles": 0.6, "carpet": 0.5,
        "concrete": 1.0, "plaster": 1.0, "striped wallpaper": 0.4, "panels": 0.6,
        "wood grain": 0.5}
FLOORS = ("planks", "dark planks", "tiles", "large tiles", "carpet", "concrete")
WALLS = ("plaster", "striped wallpaper", "panels")


def _noise(rng: np.random.Generator, cells: int) -> np.ndarray:
    """Smooth value noise in [0, 1] on a grid of ``cells`` per side that wraps at the edges."""
    grid = rng.uniform(0, 1, (cells, cells))
    x = np.arange(SIZE) * cells / SIZE
    i = x.astype(int)
    f = x - i
    j = (i + 1) % cells
    a = grid[i][:, i] * (1 - f)[None, :] + grid[i][:, j] * f[None, :]
    b = grid[j][:, i] * (1 - f)[None, :] + grid[j][:, j] * f[None, :]
    return a * (1 - f)[:, None] + b * f[:, None]


def _planks(rng, y, x, planks: int) -> np.ndarray:
    """Boards along x, ``planks`` to a tile, each its own shade, with seams and one joint each."""
    width = SIZE // planks
    board = y // width
    bend = _noise(rng, 4) * 3.0
    grain = 0.5 + 0.5 * np.sin(2 * np.pi * (y % width) / width * 3 + bend)
    shade = rng.uniform(-0.07, 0.07, planks)[board]
    seams = ((y % width) < 2) * -0.3
    offsets = rng.integers(0, SIZE, planks)[board]
    joints = (((x + offsets) % SIZE) < 2) * -0.25
    return 0.8 + 0.07 * grain + shade + seams + joints + 0.04 * _noise(rng, 32)


def _tiles(rng, y, x, per_side: int) -> np.ndarray:
    tile = SIZE // per_side
    grout = ((y % tile) < 3) | ((x % tile) < 3)
    shade = rng.uniform(-0.04, 0.04, (per_side, per_side))[y // tile, x // tile]
    return np.where(grout, 0.62, 0.92 + shade + 0.04 * _noise(rng, 16))


def luminance(name: str, rng: np.random.Generator) -> np.ndarray:
    """(SIZE, SIZE) brightness in about [0.5, 1] for the named texture's tile."""
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    patterns = {
        "planks": lambda: _planks(rng, y, x, 4),  # SIZE // planks must divide SIZE
        "dark planks": lambda: _planks(rng, y, x, 8) - 0.1,
        "wood grain": lambda: 0.85 + 0.08 * np.sin(2 * np.pi * (y / SIZE * 9 + _noise(rng, 4)))
        + 0.03 * _noise(rng, 32),
        "tiles": lambda: _tiles(rng, y, x, 2),
        "large tiles": lambda: _tiles(rng, y, x, 1),
        "carpet": lambda: 0.82 + 0.1 * _noise(rng, 64) + 0.06 * _noise(rng, 8),
        "concrete": lambda: 0.84 + 0.08 * _noise(rng, 8) + 0.05 * _noise(rng, 64),
        "plaster": lambda: 0.9 + 0.05 * _noise(rng, 8) + 0.03 * _noise(rng, 64),
        "striped wallpaper": lambda: 0.86 + 0.08 * ((x * 10 // SIZE) % 2) + 0.02 * _noise(rng, 32),
        "panels": lambda: np.where((y < 6) | (x < 6) | (y > SIZE - 7) | (x > SIZE - 7), 0.74,
                                   0.93) + 0.02 * _noise(rng, 16),
    }
    if name not in patterns:
        raise KeyError(f"unknown texture {name!r}; known: {', '.join(patterns)}")
    return patterns[name]()


def _seed(name: str) -> int:
    return int.from_bytes(hashlib.sha256(f"{name}/{VERSION}".encode()).digest()[:8], "little")


def cache_dir() -> Path:
    return cache.root() / f"textures-v{VERSION}"


@functools.lru_cache(maxsize=None)
def texture_path(name: str) -> str:
    """The PNG of a texture's tile, written the first time a process asks for it."""
    from PIL import Image

    path = cache_dir() / f"{name.replace(' ', '-')}.png"
    if not path.exists():
        lum = np.clip(luminance(name, np.random.default_rng(_seed(name))), 0, 1)
        grey = (lum * 255).astype(np.uint8)
        cache.atomic_write(path, lambda p: Image.fromarray(np.stack([grey] * 3, -1)).save(p, "PNG"))
    return str(path)


@functools.lru_cache(maxsize=None)
def plane_mesh(width: float, height: float, unit: float, cells: int = 12) -> str:
    """An OBJ of a width x height plane in its x-y, facing +z, in cells x cells quads whose UVs
    repeat a texture tile every ``unit`` metres."""
    path = cache_dir() / f"plane-{width:.3f}x{height:.3f}-{unit:.3f}-{cells}.obj"
    if path.exists():
        return str(path)
    lines = []
    for j in range(cells + 1):
        for i in range(cells + 1):
            lines.append(f"v {(i / cells - 0.5) * width:.5f} {(j / cells - 0.5) * height:.5f} 0")
    for j in range(cells + 1):
        for i in range(cells + 1):
            lines.append(f"vt {i / cells * width / unit:.5f} {j / cells * height / unit:.5f}")
    lines.append("vn 0 0 1")
    for j in range(cells):
        for i in range(cells):
            a = j * (cells + 1) + i + 1
            b, c, d = a + 1, a + cells + 2, a + cells + 1
            lines += [f"f {a}/{a}/1 {b}/{b}/1 {c}/{c}/1", f"f {a}/{a}/1 {c}/{c}/1 {d}/{d}/1"]
    cache.atomic_write(path, lambda p: p.write_text("\n".join(lines) + "\n", encoding="ascii"))
    return str(path)
