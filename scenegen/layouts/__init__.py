"""Layout registry.  A layout is one module that registers a ``build(cid, rng, cfg) -> Stage``.

Adding a layout takes one file: write ``scenegen/layouts/<name>.py`` with a function decorated by
``@register("<name>")``; every module of this package is imported below.  A world whose layout
differs registers its own builder, ``@register("<name>", world="v2")`` in its own file; a world
with no builder of its own for a layout uses v1's.
"""
from __future__ import annotations

from typing import Callable

from .base import Source, Stage, Surface

LAYOUTS: dict[str, Callable] = {}  # v1's builders, by layout name
WORLD_LAYOUTS: dict[tuple[str, str], Callable] = {}  # (world, layout) -> a later world's builder


def register(name: str, world: str = "v1"):
    def deco(fn):
        if world == "v1":
            LAYOUTS[name] = fn
        else:
            WORLD_LAYOUTS[(world, name)] = fn
        return fn
    return deco


def get_layout(name: str, world: str = "v1") -> Callable:
    if (world, name) in WORLD_LAYOUTS:
        return WORLD_LAYOUTS[(world, name)]
    try:
        return LAYOUTS[name]
    except KeyError:
        raise KeyError(f"unknown layout {name!r}; known: {', '.join(LAYOUTS)}") from None


def _import_all() -> None:
    import importlib
    import pkgutil
    for mod in sorted(m.name for m in pkgutil.iter_modules(__path__)):
        if mod != "base":
            importlib.import_module(f"{__name__}.{mod}")


_import_all()  # registration side effects; boxes before mixed and room, alphabetically

__all__ = ["LAYOUTS", "WORLD_LAYOUTS", "register", "get_layout", "Source", "Stage", "Surface"]
