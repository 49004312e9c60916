"""Draws, per scene and from its seed, between the boxes and the room layouts."""
from __future__ import annotations

import numpy as np

from . import LAYOUTS, register


@register("mixed")
def build(cid: int, rng: np.random.Generator, cfg):
    name = "room" if rng.uniform() < cfg.mixed_room_share else "boxes"
    return LAYOUTS[name](cid, rng, cfg)
