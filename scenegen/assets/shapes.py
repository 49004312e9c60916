"""Small helpers for procedural builders: parts in body-frame metres, palette accents.

Builders follow scenegen.catalogue's convention: ``build(cat, rng, length, colour, rgba)``
with ``length`` the longest dimension, long objects along x, lying on their flat side, and the
body origin at the centre of their box.  A builder returns ``(asset, parts)``.
"""
from __future__ import annotations

import math

from ..catalogue import ALONG_X, IDENTITY, PALETTE, Part

ALONG_Y = (math.sin(-math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))  # cylinder axis z -> y
STEEL = (0.72, 0.72, 0.74, 1.0)  # the grey of metal parts: named "grey" by the colour rule
WOOD = (0.62, 0.42, 0.22, 1.0)  # named "brown"


def accent(name: str) -> tuple[float, float, float, float]:
    """A palette colour without jitter, for details whose colour is never named."""
    return (*PALETTE[name], 1.0)


def box(half, rgba, offset=(0.0, 0.0, 0.0), orn=IDENTITY) -> Part:
    return Part("box", tuple(float(h) for h in half), tuple(rgba),
                tuple(float(o) for o in offset), orn)


def cyl(radius, length, rgba, offset=(0.0, 0.0, 0.0), orn=IDENTITY) -> Part:
    """A cylinder whose axis is z (IDENTITY), x (ALONG_X) or y (ALONG_Y)."""
    return Part("cylinder", (float(radius), float(length)), tuple(rgba),
                tuple(float(o) for o in offset), orn)


def ball(radius, rgba, offset=(0.0, 0.0, 0.0)) -> Part:
    return Part("sphere", (float(radius),), tuple(rgba), tuple(float(o) for o in offset))


def yaw(deg: float) -> tuple[float, float, float, float]:
    a = math.radians(deg) / 2
    return (0.0, 0.0, math.sin(a), math.cos(a))


def x_cyl_yaw(deg: float) -> tuple[float, float, float, float]:
    """A cylinder along x, then turned ``deg`` degrees about z (for scissor blades, bananas)."""
    ax, ay, az, aw = yaw(deg)
    bx, by, bz, bw = ALONG_X
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def handled(length, rng, rgba, head_share, head_half_y, head_half_z, head_rgba, name,
            handle_ratio=0.045):
    """A long tool lying along x: a flat handle in the main colour and a head at +x."""
    handle_len = length * (1 - head_share)
    hw = length * handle_ratio * rng.uniform(0.9, 1.1)
    x0 = -length / 2
    parts = [box((handle_len / 2, hw, hw * 0.45), rgba, (x0 + handle_len / 2, 0, 0)),
             box((length * head_share / 2, head_half_y, head_half_z), head_rgba,
                 (x0 + handle_len + length * head_share / 2, 0, 0))]
    return f"procedural:{name}", parts
