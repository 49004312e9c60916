"""Layout registry.  A layout is one module that registers a ``build(cid, rng, cfg) -> Stage``.

Adding a layout takes one file: write ``scenegen/layouts/<name>.py`` with a function decorated by
``@register("<name>")``; every module of this package is imported below.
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


def _import_all() -> None:
    import importlib
    import pkgutil
    for mod in sorted(m.name for m in pkgutil.iter_modules(__path__)):
        if mod != "base":
            importlib.import_module(f"{__name__}.{mod}")


_import_all()  # registration side effects; boxes before mixed and room, alphabetically

__all__ = ["LAYOUTS", "register", "get_layout", "Source", "Stage", "Surface"]
