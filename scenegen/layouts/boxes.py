"""PFN-PIC-like top view: four open boxes in a 2x2 grid; objects are dropped into them."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..bodies import box_part, create_body, textured_plane
from ..camera import CameraSpec
from ..worlds import get_world
from . import register
from .base import Source, Stage, Surface, jitter_colour, sample_light

INNER = (0.36, 0.28)  # inner width (x) and depth (y) of a box, metres
WALL = 0.012
RIM = 0.09  # wall height above the box floor
BOTTOM = 0.01
GAP = 0.015
NAMES = {"tl": "top left box", "tr": "top right box", "bl": "bottom left box",
         "br": "bottom right box"}
FLOORS = [(0.22, 0.22, 0.24), (0.35, 0.3, 0.27), (0.55, 0.5, 0.45), (0.3, 0.33, 0.38),
          (0.45, 0.36, 0.25)]
BOX_COLOURS = [(0.92, 0.92, 0.9), (0.8, 0.82, 0.85), (0.85, 0.8, 0.7), (0.7, 0.8, 0.9),
               (0.75, 0.75, 0.75)]
LINERS = [(0.97, 0.97, 0.95), (0.93, 0.92, 0.88), (0.9, 0.92, 0.95)]


def _box_parts(rgba, liner):
    hx, hy = INNER[0] / 2 + WALL, INNER[1] / 2 + WALL
    zc = BOTTOM + RIM / 2
    return [
        box_part((hx, hy, BOTTOM / 2), liner, (0, 0, BOTTOM / 2)),
        box_part((WALL / 2, hy, RIM / 2), rgba, (-hx + WALL / 2, 0, zc)),
        box_part((WALL / 2, hy, RIM / 2), rgba, (hx - WALL / 2, 0, zc)),
        box_part((hx, WALL / 2, RIM / 2), rgba, (0, -hy + WALL / 2, zc)),
        box_part((hx, WALL / 2, RIM / 2), rgba, (0, hy - WALL / 2, zc)),
    ]


@dataclass(frozen=True)
class Look:
    """The colours of a boxes stage and its light: what a later world may change."""

    floors: list
    box_colours: list
    liners: list
    light: Callable  # rng -> the light record
    floor_texture: str | None = None  # None: a flat floor (world v1)


V1_LOOK = Look(FLOORS, BOX_COLOURS, LINERS, sample_light)


@register("boxes")
def build(cid: int, rng: np.random.Generator, cfg) -> Stage:
    return build_stage(cid, rng, cfg, V1_LOOK)


def build_stage(cid: int, rng: np.random.Generator, cfg, look: Look) -> Stage:
    compound = get_world(cfg.world).compound_bodies
    floor_rgb = look.floors[int(rng.integers(len(look.floors)))]
    floor = jitter_colour(rng, floor_rgb, 0.04)
    create_body(cid, [box_part((1.5, 1.5, 0.01), floor, (0, 0, -0.01))], 0.0, (0, 0, 0),
                compound=compound)
    if look.floor_texture is not None:  # drawn over the flat floor, which catches what falls
        textured_plane(cid, (1.6, 1.3), (0, 0, 0.0005), (0, 0, 0, 1), look.floor_texture, floor)
    box_rgba = jitter_colour(rng, look.box_colours[int(rng.integers(len(look.box_colours)))],
                             0.03)
    liner = jitter_colour(rng, look.liners[int(rng.integers(len(look.liners)))], 0.02)
    dx = INNER[0] / 2 + WALL + GAP / 2
    dy = INNER[1] / 2 + WALL + GAP / 2
    sources = []
    # Image up is world +y, image right is world +x: "top left" is (-x, +y).
    for sid, (sx, sy) in {"tl": (-1, 1), "tr": (1, 1), "bl": (-1, -1), "br": (1, -1)}.items():
        centre = (sx * dx, sy * dy)
        create_body(cid, _box_parts(box_rgba, liner), 0.0, (*centre, 0.0), compound=compound)
        inside = Surface("inside", "inside", centre, (INNER[0] / 2, INNER[1] / 2), BOTTOM,
                         clearance=0.3)
        sources.append(Source(sid, NAMES[sid], "box", [inside], {}, box_height=RIM))
    # High and narrow, like PFN-PIC's ceiling camera: little perspective, the grid and a margin.
    height = 1.6 + rng.uniform(-0.04, 0.04)
    eye = (rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), height)
    target = (eye[0] + rng.uniform(-0.01, 0.01), eye[1] + rng.uniform(-0.01, 0.01), 0.0)
    yaw = np.radians(rng.uniform(-2.0, 2.0))
    camera = CameraSpec(tuple(float(v) for v in eye), tuple(float(v) for v in target),
                        (float(np.sin(yaw)), float(np.cos(yaw)), 0.0),
                        float(26.0 + rng.uniform(-0.5, 0.5)), cfg.width, cfg.height)
    n = int(rng.integers(cfg.box_objects[0], cfg.box_objects[1] + 1))
    return Stage("boxes", camera, sources, n, look.light(rng),
                 {"floor_rgb": [round(c, 4) for c in floor[:3]],
                  "box_rgb": [round(c, 4) for c in box_rgba[:3]]})
