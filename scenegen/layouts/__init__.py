"""Layout registry.  A layout is one module that registers a ``build(cid, rng, cfg) -> Stage``.

Adding a layout takes one file: write ``scenegen/layouts/<name>.py`` with a function decorated by
``@register("<name>")`` and import it below.
"""
from __future__ import annotations

from typing import Callable

from .base import Source, Stage, Surface

LAYOUTS: dict[str, Callable] = {}


def register(name: str):
    def deco(fn):
        LAYOUTS[name] = fn
        return fn
    return deco


def get_layout(name: str) -> Callable:
    try:
        return LAYOUTS[name]
    except KeyError:
        raise KeyError(f"unknown layout {name!r}; known: {', '.join(LAYOUTS)}") from None


from . import boxes, room, mixed  # noqa: E402,F401  (registration side effects)

__all__ = ["LAYOUTS", "register", "get_layout", "Source", "Stage", "Surface"]
