"""What a layout hands to the scene builder: the camera, the sources and their support surfaces."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..camera import CameraSpec


@dataclass
class Surface:
    """An axis-aligned support rectangle on which objects rest, with free height above it."""

    surface_id: str  # "inside", "top", "row0" ...
    name: str  # the words for it: "inside", "top", "upper row"
    center: tuple[float, float]  # world x, y
    half: tuple[float, float]  # half extents of the usable area (walls already inset)
    z: float  # height of the support
    clearance: float  # free height above the support
    spawn_front: float = 1.0  # share of the depth (from the front, -y side) used for spawning

    @property
    def area(self) -> float:
        return 4 * self.half[0] * self.half[1]

    def contains(self, pos, margin: float = 0.015) -> bool:
        x, y, z = pos
        return (abs(x - self.center[0]) <= self.half[0] + margin
                and abs(y - self.center[1]) <= self.half[1] + margin
                and self.z - 0.02 <= z <= self.z + self.clearance)

    def region_corners(self, height: float | None = None) -> np.ndarray:
        """(8, 3) corners of the space above the surface, up to ``height`` (default clearance)."""
        h = self.clearance if height is None else height
        cx, cy = self.center
        hx, hy = self.half
        return np.array([[cx + sx * hx, cy + sy * hy, self.z + sz * h]
                         for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)])


@dataclass
class Source:
    source_id: str
    name: str  # "top left box", "wooden shelf"
    kind: str  # box, table, shelf, wagon, cabinet, bed
    surfaces: list[Surface]
    attributes: dict = field(default_factory=dict)  # material, color, ...
    # Height of the region projected for the source's box; None = each surface's clearance.
    box_height: float | None = None


@dataclass
class Stage:
    layout: str
    camera: CameraSpec
    sources: list[Source]
    n_objects: int
    light: dict
    scenery: dict = field(default_factory=dict)  # floor / wall colours, for the record
    max_object_length: float | None = None  # a cap on objects' length besides clearance


def sample_light(rng: np.random.Generator) -> dict:
    """Light direction on the upper hemisphere, and its intensity split into ambient/diffuse."""
    az = rng.uniform(0, 2 * np.pi)
    el = rng.uniform(np.radians(35), np.radians(85))
    direction = [float(np.cos(el) * np.cos(az)), float(np.cos(el) * np.sin(az)),
                 float(np.sin(el))]
    tint = rng.uniform(0.9, 1.0, 3)
    return {"direction": [round(v, 6) for v in direction],
            "color": [round(float(v), 6) for v in tint],
            "distance": 2.0,
            "ambient": round(float(rng.uniform(0.45, 0.7)), 6),
            "diffuse": round(float(rng.uniform(0.3, 0.6)), 6),
            "specular": round(float(rng.uniform(0.0, 0.15)), 6)}


def jitter_colour(rng: np.random.Generator, rgb, amount: float = 0.05):
    r, g, b = np.clip(np.asarray(rgb) + rng.uniform(-amount, amount, 3), 0, 1)
    return (float(r), float(g), float(b), 1.0)
