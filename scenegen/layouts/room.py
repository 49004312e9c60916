"""A home corner seen in perspective from a robot's eye height; furniture pieces are the sources.

Each piece is built from boxes and cylinders and named by a material or colour word ("wooden
shelf", "grey wagon").  Its support surfaces (table top, shelf rows, wagon tiers) are recorded,
so instructions can say "on the upper row of the shelf".
"""
from __future__ import annotations

import numpy as np

from ..bodies import box_part, create_body
from ..camera import CameraSpec
from ..catalogue import Part
from . import register
from .base import Source, Stage, Surface, jitter_colour, sample_light

MATERIALS = {"wooden": (0.55, 0.37, 0.2), "white": (0.93, 0.93, 0.9), "black": (0.12, 0.12, 0.12),
             "grey": (0.5, 0.5, 0.52), "red": (0.75, 0.15, 0.12), "blue": (0.2, 0.35, 0.7),
             "green": (0.25, 0.55, 0.3), "metal": (0.72, 0.74, 0.77), "pink": (0.9, 0.6, 0.7)}
KIND_MATERIALS = {
    "table": ("wooden", "white", "black", "grey"),
    "shelf": ("wooden", "white", "black", "grey"),
    "wagon": ("grey", "white", "red", "blue", "metal"),
    "cabinet": ("wooden", "white", "grey", "black"),
    "bed": ("blue", "white", "grey", "pink", "green"),
}
WIDTH = {"table": (0.45, 0.7), "shelf": (0.4, 0.6), "wagon": (0.35, 0.5),
         "cabinet": (0.4, 0.6), "bed": (0.6, 0.8)}
ROW_NAMES = {1: ["row"], 2: ["lower row", "upper row"], 3: ["bottom row", "middle row", "top row"],
             4: ["bottom row", "second row", "third row", "top row"]}
T = 0.025  # board thickness


def _table(rng, w, d, rgba):
    h = rng.uniform(0.4, 0.7)
    parts = [box_part((w / 2, d / 2, T / 2), rgba, (0, 0, h - T / 2))]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(box_part((0.02, 0.02, (h - T) / 2), rgba,
                                  (sx * (w / 2 - 0.03), sy * (d / 2 - 0.03), (h - T) / 2)))
    return parts, [("top", "top", h, 0.35, 1.0)]


def _shelf(rng, w, d, rgba):
    rows = int(rng.integers(2, 5))
    row_h = rng.uniform(0.22, 0.28)  # four rows stay below 1.2 m, inside the frame
    base = 0.06
    parts = [box_part((T / 2, d / 2, (base + rows * row_h + T) / 2), rgba,
                      (sx * (w / 2 - T / 2), 0, (base + rows * row_h + T) / 2)) for sx in (-1, 1)]
    parts.append(box_part((w / 2, T / 4, (base + rows * row_h + T) / 2), rgba,
                          (0, d / 2 - T / 4, (base + rows * row_h + T) / 2)))
    surfaces = []
    for k in range(rows + 1):
        z = base + k * row_h
        parts.append(box_part((w / 2 - T, d / 2, T / 2), rgba, (0, 0, z)))
        if k < rows:
            surfaces.append((f"row{k}", ROW_NAMES[rows][k], z + T / 2, row_h - T, 0.6))
    return parts, surfaces


def _wagon(rng, w, d, rgba):
    lower, upper = 0.18, rng.uniform(0.6, 0.75)
    parts = [box_part((w / 2, d / 2, T / 2), rgba, (0, 0, z)) for z in (lower, upper)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(box_part((0.012, 0.012, (upper - 0.06) / 2), rgba,
                                  (sx * (w / 2 - 0.015), sy * (d / 2 - 0.015), 0.06 + (upper - 0.06) / 2)))
            parts.append(Part("cylinder", (0.03, 0.025), (0.1, 0.1, 0.1, 1.0),
                              (sx * (w / 2 - 0.04), sy * (d / 2 - 0.04), 0.03),
                              (0.7071068, 0.0, 0.0, 0.7071068)))
    return parts, [("lower", "lower tier", lower + T / 2, upper - lower - T, 1.0),
                   ("upper", "upper tier", upper + T / 2, 0.35, 1.0)]


def _cabinet(rng, w, d, rgba):
    h = rng.uniform(0.6, 0.9)
    door = jitter_colour(rng, rgba[:3], 0.06)
    parts = [box_part((w / 2, d / 2, h / 2), rgba, (0, 0, h / 2)),
             box_part((w / 4 - 0.01, 0.005, h / 2 - 0.05), door, (-w / 4, -d / 2 - 0.005, h / 2)),
             box_part((w / 4 - 0.01, 0.005, h / 2 - 0.05), door, (w / 4, -d / 2 - 0.005, h / 2))]
    for sx in (-1, 1):
        parts.append(box_part((0.008, 0.01, 0.04), (0.7, 0.7, 0.7, 1.0),
                              (sx * 0.04, -d / 2 - 0.015, h * 0.6)))
    return parts, [("top", "top", h, 0.35, 1.0)]


def _bed(rng, w, d, rgba):
    h = rng.uniform(0.38, 0.48)
    frame = jitter_colour(rng, MATERIALS["wooden"], 0.05)
    parts = [box_part((w / 2, d / 2, (h - 0.12) / 2), frame, (0, 0, (h - 0.12) / 2)),
             box_part((w / 2 - 0.01, d / 2 - 0.01, 0.06), rgba, (0, 0, h - 0.06)),
             box_part((w / 2, 0.02, 0.25), frame, (0, d / 2 - 0.02, h + 0.05)),
             box_part((w / 2 - 0.12, 0.09, 0.04), (0.96, 0.96, 0.96, 1.0),
                      (0, d / 2 - 0.14, h + 0.04))]
    return parts, [("top", "top", h, 0.35, 0.7)]


BUILDERS = {"table": _table, "shelf": _shelf, "wagon": _wagon, "cabinet": _cabinet, "bed": _bed}


def _pick_pieces(rng, n):
    """n (kind, material) pairs with distinct names; at most one bed, shelves favoured."""
    kinds = list(BUILDERS)
    weights = np.array([1.0, 1.3, 0.9, 1.0, 0.5])
    chosen: list[tuple[str, str]] = []
    while len(chosen) < n:
        kind = str(rng.choice(kinds, p=weights / weights.sum()))
        if kind == "bed" and any(k == "bed" for k, _ in chosen):
            continue
        material = str(rng.choice(KIND_MATERIALS[kind]))
        if (kind, material) not in chosen:
            chosen.append((kind, material))
    return chosen


def camera_and_count(rng: np.random.Generator, cfg) -> tuple[CameraSpec, int]:
    """The robot's-eye camera over the furniture, and how many objects to ask for (both worlds'
    rooms draw these in this order, after their furniture)."""
    eye_h = float(rng.uniform(0.95, 1.25))
    eye = (float(rng.uniform(-0.05, 0.05)), float(rng.uniform(-0.05, 0.05)), eye_h)
    target = (float(rng.uniform(-0.06, 0.06)), 1.6, float(rng.uniform(0.3, 0.45)))
    camera = CameraSpec(eye, target, (0.0, 0.0, 1.0), float(60.0 + rng.uniform(-2, 2)),
                        cfg.width, cfg.height)
    return camera, int(rng.integers(cfg.room_objects[0], cfg.room_objects[1] + 1))


@register("room")
def build(cid: int, rng: np.random.Generator, cfg) -> Stage:
    floor = jitter_colour(rng, [(0.55, 0.42, 0.3), (0.7, 0.68, 0.62), (0.4, 0.4, 0.42),
                                (0.62, 0.5, 0.38)][int(rng.integers(4))], 0.04)
    wall = jitter_colour(rng, [(0.92, 0.9, 0.85), (0.85, 0.88, 0.9), (0.9, 0.86, 0.8),
                               (0.8, 0.85, 0.8)][int(rng.integers(4))], 0.03)
    back_y = 1.75
    side = float(rng.choice([-1.0, 1.0]))
    create_body(cid, [box_part((3.0, 3.0, 0.01), floor, (0, 0, -0.01)),
                      box_part((3.0, 0.02, 1.4), wall, (0, back_y + 0.02, 1.4)),
                      box_part((0.02, 3.0, 1.4), wall, (side * 1.6, 0, 1.4))], 0.0, (0, 0, 0))
    n = int(rng.integers(cfg.room_sources[0], cfg.room_sources[1] + 1))
    pieces = _pick_pieces(rng, n)
    widths = np.array([rng.uniform(*WIDTH[k]) for k, _ in pieces])
    gaps = rng.uniform(0.05, 0.15, n - 1)
    avail = 1.55  # what a 60-degree camera sees across at the furniture's front edge
    scale = min(1.0, (avail - gaps.sum()) / widths.sum())
    widths *= scale
    x = -(widths.sum() + gaps.sum()) / 2
    sources = []
    for i, ((kind, material), w) in enumerate(zip(pieces, widths)):
        d = float(rng.uniform(0.32, 0.45)) if kind != "bed" else float(rng.uniform(0.6, 0.8))
        cx = float(x + w / 2)
        cy = float(back_y - d / 2 - rng.uniform(0.02, 0.25))
        x += w + (gaps[i] if i < n - 1 else 0.0)
        rgba = jitter_colour(rng, MATERIALS[material], 0.04)
        parts, surfs = BUILDERS[kind](rng, float(w), d, rgba)
        create_body(cid, parts, 0.0, (cx, cy, 0.0))
        inset = 0.035 if kind != "shelf" else 0.03
        surfaces = [Surface(sid, name, (cx, cy), (float(w) / 2 - inset, d / 2 - inset), float(z),
                            float(clear), front) for sid, name, z, clear, front in surfs]
        sources.append(Source(f"{kind}{sum(k == kind for k, _ in pieces[:i])}",
                              f"{material} {kind}", kind, surfaces,
                              {"material": material, "width": round(float(w), 4)},
                              box_height=None))
    camera, n_obj = camera_and_count(rng, cfg)
    return Stage("room", camera, sources, n_obj, sample_light(rng),
                 {"floor_rgb": [round(c, 4) for c in floor[:3]],
                  "wall_rgb": [round(c, 4) for c in wall[:3]], "corner_side": side})
