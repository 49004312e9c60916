"""World v2's room: more kinds of furniture, textured floor and walls, a varied light, clutter.

v1's pieces (table, shelf, wagon, cabinet, bed) are reused as they are; v2 adds a sofa, a kitchen
counter, a desk with a shelf under its top and a sideboard with an open middle shelf, and names
pieces by more colours ("dark green bookcase" in the instructions' words).  Wooden pieces carry a
wood-grain texture.  The light's colour temperature, strength and direction vary more than v1's,
and the floor and walls are one of several textures, tinted.
"""
from __future__ import annotations

import numpy as np

from ..bodies import box_part, create_body, textured_body, textured_plane
from .. import textures
from ..worlds import get_world
from . import register
from .base import Source, Stage, Surface, jitter_colour
from .room import BUILDERS as V1_BUILDERS, camera_and_count, MATERIALS as V1_MATERIALS, T, WIDTH as V1_WIDTH

MATERIALS = {**V1_MATERIALS, "dark green": (0.12, 0.3, 0.18), "beige": (0.85, 0.78, 0.62),
             "navy": (0.12, 0.16, 0.36), "yellow": (0.9, 0.75, 0.2)}
KIND_MATERIALS = {
    "table": ("wooden", "white", "black", "grey"),
    "shelf": ("wooden", "white", "black", "grey", "dark green", "navy"),
    "wagon": ("grey", "white", "red", "blue", "metal"),
    "cabinet": ("wooden", "white", "grey", "black", "dark green"),
    "bed": ("blue", "white", "grey", "pink", "green"),
    "sofa": ("grey", "beige", "blue", "green", "red", "navy"),
    "counter": ("white", "grey", "wooden", "black"),
    "desk": ("wooden", "white", "black", "grey"),
    "sideboard": ("wooden", "white", "dark green", "navy", "yellow"),
}
WIDTH = {**V1_WIDTH, "sofa": (0.7, 0.95), "counter": (0.5, 0.8), "desk": (0.55, 0.8),
         "sideboard": (0.5, 0.75)}
DEPTH = {"bed": (0.6, 0.8), "sofa": (0.45, 0.6), "counter": (0.4, 0.5)}
WEIGHTS = {"table": 1.0, "shelf": 1.2, "wagon": 0.7, "cabinet": 0.8, "bed": 0.4, "sofa": 0.7,
           "counter": 0.9, "desk": 0.9, "sideboard": 0.9}
ONE_ONLY = ("bed", "sofa")  # a room corner has at most one of each
MIN_HALF = 0.005  # metres: the smallest half extent a surface keeps
LIGHT_TINTS = {"warm": (1.0, 0.86, 0.7), "neutral": (1.0, 0.97, 0.92), "cool": (0.85, 0.92, 1.0)}


def _sofa(rng, w, d, rgba):
    seat = rng.uniform(0.38, 0.45)
    cushion = jitter_colour(rng, rgba[:3], 0.05)
    arm = min(rng.uniform(0.08, 0.12), 0.15 * w)  # a sofa squeezed to fit keeps a seat
    parts = [box_part((w / 2, d / 2, (seat - 0.08) / 2), rgba, (0, 0, (seat - 0.08) / 2)),
             box_part((w / 2 - arm, d / 2 - 0.1, 0.04), cushion, (0, -0.05, seat - 0.04)),
             box_part((w / 2, 0.1, 0.22), rgba, (0, d / 2 - 0.1, seat + 0.18))]
    for sx in (-1, 1):
        parts.append(box_part((arm / 2, d / 2, 0.12), rgba, (sx * (w / 2 - arm / 2), 0, seat)))
    # The seat's usable area: between the arms, in front of the back rest (which fills the
    # last 0.2 m of the depth).
    return parts, [("seat", "seat", seat, 0.35, 1.0)], {"inset": (arm + 0.02, 0.14),
                                                        "shift_y": -0.06}


def _counter(rng, w, d, rgba):
    h = rng.uniform(0.85, 0.92)
    top = jitter_colour(rng, [(0.9, 0.9, 0.88), (0.3, 0.3, 0.32), (0.6, 0.55, 0.5)]
                        [int(rng.integers(3))], 0.03)
    parts = [box_part((w / 2, d / 2 - 0.02, (h - 0.04) / 2), rgba, (0, 0.02, (h - 0.04) / 2)),
             box_part((w / 2 + 0.01, d / 2, 0.02), top, (0, 0, h - 0.02))]
    for sx in (-1, 1):
        parts.append(box_part((0.03, 0.005, 0.008), (0.75, 0.75, 0.75, 1.0),
                              (sx * w / 4, -d / 2 - 0.002, h - 0.12)))
    return parts, [("top", "top", h, 0.35, 1.0)], {"top": [round(c, 4) for c in top[:3]]}


def _desk(rng, w, d, rgba):
    h = rng.uniform(0.72, 0.78)
    shelf = 0.2
    parts = [box_part((w / 2, d / 2, T / 2), rgba, (0, 0, h - T / 2)),
             box_part((w / 2 - 0.04, d / 2 - 0.02, T / 2), rgba, (0, 0.02, shelf))]
    for sx in (-1, 1):
        parts.append(box_part((0.02, d / 2, (h - T) / 2), rgba, (sx * (w / 2 - 0.02), 0, (h - T) / 2)))
    return parts, [("lower", "lower shelf", shelf + T / 2, h - shelf - 2 * T, 1.0),
                   ("top", "top", h, 0.35, 1.0)], {}


def _sideboard(rng, w, d, rgba):
    h = rng.uniform(0.7, 0.85)
    mid = h * 0.45
    door = jitter_colour(rng, rgba[:3], 0.05)
    parts = [box_part((w / 2, d / 2, T / 2), rgba, (0, 0, h - T / 2)),
             box_part((w / 2, d / 2, T / 2), rgba, (0, 0, mid)),
             box_part((w / 2, d / 2, 0.05), rgba, (0, 0, 0.05)),
             box_part((w / 2, T / 4, h / 2), rgba, (0, d / 2 - T / 4, h / 2)),
             box_part((w / 2 - 0.01, 0.005, (mid - 0.12) / 2), door,
                      (0, -d / 2 - 0.005, 0.1 + (mid - 0.12) / 2))]
    for sx in (-1, 1):
        parts.append(box_part((T / 2, d / 2, h / 2), rgba, (sx * (w / 2 - T / 2), 0, h / 2)))
    return parts, [("middle", "middle shelf", mid + T / 2, h - mid - 2 * T, 0.6),
                   ("top", "top", h, 0.35, 1.0)], {}


def _v1(kind):
    def build(rng, w, d, rgba):
        parts, surfaces = V1_BUILDERS[kind](rng, w, d, rgba)
        return parts, surfaces, {}
    return build


BUILDERS = {**{k: _v1(k) for k in V1_BUILDERS}, "sofa": _sofa, "counter": _counter,
            "desk": _desk, "sideboard": _sideboard}


def _pick_pieces(rng, n):
    """n (kind, material) pairs with distinct names; at most one bed and one sofa."""
    kinds = list(BUILDERS)
    weights = np.array([WEIGHTS[k] for k in kinds])
    chosen: list[tuple[str, str]] = []
    while len(chosen) < n:
        kind = str(rng.choice(kinds, p=weights / weights.sum()))
        if kind in ONE_ONLY and any(k == kind for k, _ in chosen):
            continue
        material = str(rng.choice(KIND_MATERIALS[kind]))
        if (kind, material) not in chosen:
            chosen.append((kind, material))
    return chosen


def sample_light_v2(rng: np.random.Generator) -> dict:
    """v1's light with a colour temperature, and wider ranges of strength and elevation."""
    az = rng.uniform(0, 2 * np.pi)
    el = rng.uniform(np.radians(25), np.radians(85))
    direction = [float(np.cos(el) * np.cos(az)), float(np.cos(el) * np.sin(az)), float(np.sin(el))]
    tint_name = str(rng.choice(list(LIGHT_TINTS)))
    tint = np.clip(np.array(LIGHT_TINTS[tint_name]) * rng.uniform(0.95, 1.0, 3), 0, 1)
    return {"direction": [round(v, 6) for v in direction],
            "color": [round(float(v), 6) for v in tint], "distance": 2.0,
            "ambient": round(float(rng.uniform(0.4, 0.75)), 6),
            "diffuse": round(float(rng.uniform(0.25, 0.65)), 6),
            "specular": round(float(rng.uniform(0.0, 0.2)), 6), "tint": tint_name}


def _side_wall(side: float):
    """The plane's +z normal turned to face the room's middle, its x along the room's depth:
    a quarter turn about x, then a quarter turn about z (towards -x for the right wall)."""
    qx = np.array([np.sin(np.pi / 4), 0.0, 0.0, np.cos(np.pi / 4)])
    half = -side * np.pi / 4
    qz = np.array([0.0, 0.0, np.sin(half), np.cos(half)])
    x1, y1, z1, w1 = qz
    x2, y2, z2, w2 = qx
    return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)


@register("room", world="v2")
def build(cid: int, rng: np.random.Generator, cfg) -> Stage:
    compound = get_world(cfg.world).compound_bodies
    floor_tex = str(rng.choice(textures.FLOORS))
    wall_tex = str(rng.choice(textures.WALLS))
    floor = jitter_colour(rng, [(0.62, 0.45, 0.3), (0.75, 0.72, 0.66), (0.45, 0.45, 0.48),
                                (0.66, 0.55, 0.42), (0.5, 0.55, 0.6)][int(rng.integers(5))], 0.04)
    wall = jitter_colour(rng, [(0.95, 0.93, 0.88), (0.86, 0.9, 0.93), (0.93, 0.88, 0.8),
                               (0.82, 0.88, 0.82), (0.92, 0.85, 0.85)][int(rng.integers(5))], 0.03)
    back_y = 1.75
    side = float(rng.choice([-1.0, 1.0]))
    # A floor that catches what falls, under textured planes as large as the camera sees.
    create_body(cid, [box_part((3.0, 3.0, 0.01), floor, (0, 0, -0.011))], 0.0, (0, 0, 0),
                compound=compound)
    textured_plane(cid, (3.4, 2.6), (0, 0.5, 0.0), (0, 0, 0, 1), floor_tex, floor)
    textured_plane(cid, (3.4, 2.0), (0, back_y, 1.0), (0.7071068, 0, 0, 0.7071068), wall_tex, wall)
    textured_plane(cid, (2.6, 2.0), (side * 1.6, 0.5, 1.0), _side_wall(side), wall_tex, wall)
    n = int(rng.integers(cfg.room_sources[0], cfg.room_sources[1] + 1))
    pieces = _pick_pieces(rng, n)
    widths = np.array([rng.uniform(*WIDTH[k]) for k, _ in pieces])
    gaps = rng.uniform(0.05, 0.15, n - 1)
    avail = 1.55  # what a 60-degree camera sees across at the furniture's front edge
    widths *= min(1.0, (avail - gaps.sum()) / widths.sum())
    x = -(widths.sum() + gaps.sum()) / 2
    sources = []
    for i, ((kind, material), w) in enumerate(zip(pieces, widths)):
        d = float(rng.uniform(*DEPTH.get(kind, (0.32, 0.45))))
        cx = float(x + w / 2)
        cy = float(back_y - d / 2 - rng.uniform(0.02, 0.25))
        x += w + (gaps[i] if i < n - 1 else 0.0)
        rgba = jitter_colour(rng, MATERIALS[material], 0.04)
        parts, surfs, extra = BUILDERS[kind](rng, float(w), d, rgba)
        if material == "wooden":
            textured_body(cid, parts, "wood grain", (cx, cy, 0.0), compound=compound)
        else:
            create_body(cid, parts, 0.0, (cx, cy, 0.0), compound=compound)
        inset = 0.035 if kind != "shelf" else 0.03
        ix, iy = extra.pop("inset", (inset, inset))
        sy = cy + extra.pop("shift_y", 0.0)
        # Pieces squeezed to fit the view can be narrower than their insets: a surface keeps
        # at least MIN_HALF, where nothing fits and placement skips it, never a negative area.
        half = (max(MIN_HALF, float(w) / 2 - ix), max(MIN_HALF, d / 2 - iy))
        surfaces = [Surface(sid, name, (cx, sy), half, float(z), float(clear), front)
                    for sid, name, z, clear, front in surfs]
        sources.append(Source(f"{kind}{sum(k == kind for k, _ in pieces[:i])}",
                              f"{material} {kind}", kind, surfaces,
                              {"material": material, "width": round(float(w), 4), **extra},
                              box_height=None))
    camera, n_obj = camera_and_count(rng, cfg)
    return Stage("room", camera, sources, n_obj, sample_light_v2(rng),
                 {"floor": floor_tex, "floor_rgb": [round(c, 4) for c in floor[:3]],
                  "wall": wall_tex, "wall_rgb": [round(c, 4) for c in wall[:3]],
                  "corner_side": side})
