"""World v2's boxes: v1's stage in PFN-PIC's colours, measured by benchmarks/pfnpic_look.py.

PFN-PIC's photographs show a dark carpet, cream box walls and paper liners under a warm light.
TinyRenderer tints only the diffuse and specular light, not the ambient, so the warmth is put
into the colours as well as the light.  Geometry, camera and every draw's order are v1's.
"""
from __future__ import annotations

import numpy as np

from . import register
from .base import Stage, sample_light
from .boxes import Look, build_stage

LIGHT_TINT = (1.0, 0.87, 0.66)  # times uniform(0.97, 1) a channel


def warm_light(rng: np.random.Generator) -> dict:
    light = sample_light(rng)
    tint = np.array(LIGHT_TINT) * rng.uniform(0.97, 1.0, 3)
    return {**light, "color": [round(float(v), 6) for v in tint]}


PFNPIC_LOOK = Look(
    floors=[(0.17, 0.14, 0.13), (0.2, 0.16, 0.15), (0.14, 0.13, 0.14), (0.24, 0.2, 0.18)],
    box_colours=[(0.85, 0.8, 0.7), (0.8, 0.76, 0.68)],
    liners=[(0.96, 0.85, 0.64), (0.94, 0.84, 0.66)],
    light=warm_light, floor_texture="carpet")


# PFN-PIC's objects fit their box: a 36 x 28 cm box takes nothing much longer than 22 cm.
MAX_OBJECT_LENGTH = 0.22


@register("boxes", world="v2")
def build(cid: int, rng: np.random.Generator, cfg) -> Stage:
    stage = build_stage(cid, rng, cfg, PFNPIC_LOOK)
    stage.max_object_length = MAX_OBJECT_LENGTH
    return stage
