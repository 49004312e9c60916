"""Versioned worlds: what a scene may hold and which defaults shape it.

A world names the object catalogue, the layouts' builders and the settings whose defaults moved
when the world grew (objects per room, shadows).  ``v1`` is the world of every dataset made before
worlds existed: ``--world v1`` regenerates those datasets byte for byte
(tests/test_worlds.py checks sha256 digests taken from the code before this module).  A manifest
without a ``world`` setting was made in v1.  ``v2`` is the default.

Nothing here imports PyBullet.  Adding a world takes an entry in ``WORLDS``; a layout with a new
builder for it registers with ``@register(name, world=...)`` (scenegen/layouts/__init__.py),
and a layout without one keeps its v1 builder.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

DEFAULT_WORLD = "v2"


@dataclass(frozen=True)
class World:
    name: str
    summary: str  # one line for --help, the CLI's report and the docs
    room_objects: tuple[int, int]  # objects per room scene before culling, MIN-MAX
    room_sources: tuple[int, int]  # furniture pieces per room
    shadows: bool  # default of --shadows
    catalogue: str  # module with sample_object(rng, max_length) and catalogue_info()
    # Categories a scene draws its objects from, as a share of its object count (None: all
    # of them).  With a hundred categories a target would seldom have kin of its own kind, and an
    # instruction seldom need more than its noun; a pool of half the count gives most objects
    # a namesake, as in PFN-PIC's boxes, while the dataset still covers every category.
    kin_share: float | None = None
    mesh_weight: float = 1.0  # pool weight of a category with a real mesh model, against 1
    # Objects, boxes and furniture as compound rigid bodies, not chains of fixed links
    # (scenegen/bodies.py): the same shapes and colours for a quarter of the physics time.
    compound_bodies: bool = False

    def sampler(self) -> Callable:
        return _module(self.catalogue).sample_object

    def catalogue_info(self) -> dict:
        """Which catalogue a dataset was drawn from, for the manifest and the CLI."""
        module = _module(self.catalogue)
        if hasattr(module, "catalogue_info"):
            return module.catalogue_info()
        return {"name": "built-in", "description": f"built-in, {len(module.CATEGORIES)} "
                f"categories", "packages": {}, "category_ids": dict(module.CATEGORY_IDS)}


    def category_pool(self, rng, n_objects: int) -> tuple[str, ...] | None:
        """This scene's categories (drawn from ``rng``), or None to draw from them all (v1:
        no draw at all, so v1's scenes are unchanged)."""
        if self.kin_share is None:
            return None
        import math
        table = _module(self.catalogue).world_categories()
        names = list(table)
        weights = [self.mesh_weight if any(m.kind == "mesh" for m in table[c].models) else 1.0
                   for c in names]
        k = min(len(names), max(2, math.ceil(self.kin_share * n_objects)))
        p = [w / sum(weights) for w in weights]
        return tuple(str(c) for c in rng.choice(names, size=k, replace=False, p=p))


def _module(name: str):
    import importlib
    return importlib.import_module(name)


WORLDS: dict[str, World] = {w.name: w for w in [
    World("v1", "19 categories (7 pybullet_data meshes, 12 procedural), flat colours, "
                "rooms of 2-5 objects on 5 kinds of furniture",
          room_objects=(2, 5), room_sources=(2, 5), shadows=False,
          catalogue="scenegen.catalogue"),
    World("v2", "textured meshes (the LIBERO and MyoSuite asset packages with "
                "fetchlab[assets], and pybullet_data) beside procedural daily objects, rooms of "
                "5-15 objects on 9 kinds of furniture, textured floors and walls, varied lights",
          room_objects=(5, 15), room_sources=(2, 5), shadows=False,
          catalogue="scenegen.assets.catalogue", kin_share=0.5, mesh_weight=2.0,
          compound_bodies=True),
]}


def get_world(name: str) -> World:
    try:
        return WORLDS[name]
    except KeyError:
        raise KeyError(f"unknown world {name!r}; known: {', '.join(WORLDS)}") from None
