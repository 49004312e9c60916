"""Draws, per scene and from its seed, between the boxes and the room layouts."""
from __future__ import annotations

import numpy as np

from . import get_layout, register


@register("mixed")
def build(cid: int, rng: np.random.Generator, cfg):
    name = "room" if rng.uniform() < cfg.mixed_room_share else "boxes"
    return get_layout(name, cfg.world)(cid, rng, cfg)
