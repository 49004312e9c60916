"""A scene graph over the candidates, with the spatial predicates instructions use.

All predicates are defined here once; the generator chooses expressions with them and the
resolver interprets frames with them, so a description checked by the resolver means exactly
what the generator meant.

Directions use world coordinates.  In both layouts image right is world +x, and "in front" is
world -y: towards the robot, which stands at the bottom of the boxes image and at the camera
in the room.  Relations to landmarks hold only between objects on the same source surface.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

MARGIN = 0.03  # metres: smaller differences are not "left of" or "leftmost" to a person
NEXT_TO_GAP = 0.04  # metres between extents for "next to"
NEAR = 0.14  # metres between centres for "near"


@dataclass(frozen=True)
class Node:
    object_id: str
    category: str
    color: str
    size: str
    source_id: str
    surface_id: str
    x: float
    y: float
    radius: float  # half the larger horizontal extent
    # Every colour the object shows, ``color`` first: two-tone objects of world v2 carry two;
    # v1's records have one, so for them every colour test below is v1's test.
    colors: tuple[str, ...] = ()

    def shows(self, color: str) -> bool:
        return color in (self.colors or (self.color,))


class SceneGraph:
    def __init__(self, scene: dict):
        self.scene = scene
        self.nodes = {o["object_id"]: Node(
            o["object_id"], o["category"], o["color"], o["size"], o["source_id"],
            o.get("surface_id", "inside"), o["position"][0], o["position"][1],
            max(o.get("extent", [0.05, 0.05])[:2]) / 2, tuple(o.get("colors") or (o["color"],)))
            for o in scene["objects"]}
        self.sources = {s["source_id"]: s for s in scene["sources"]}
        self.layout = scene["layout"]

    def ids(self) -> list[str]:
        return list(self.nodes)

    # ------------------------------------------------------------------ relations
    def same_place(self, a: str, b: str) -> bool:
        na, nb = self.nodes[a], self.nodes[b]
        return a != b and na.source_id == nb.source_id and na.surface_id == nb.surface_id

    def relation(self, rel: str, a: str, b: str) -> bool:
        """Does ``a`` stand in relation ``rel`` to landmark ``b``?"""
        if not self.same_place(a, b):
            return False
        na, nb = self.nodes[a], self.nodes[b]
        dx, dy = na.x - nb.x, na.y - nb.y
        dist = math.hypot(dx, dy)
        if rel == "left_of":
            return -dx > MARGIN and abs(dy) < -dx
        if rel == "right_of":
            return dx > MARGIN and abs(dy) < dx
        if rel == "in_front_of":
            return -dy > MARGIN and abs(dx) < -dy
        if rel == "behind":
            return dy > MARGIN and abs(dx) < dy
        if rel == "next_to":
            return dist - na.radius - nb.radius < NEXT_TO_GAP
        if rel == "near":
            return dist < NEAR
        raise ValueError(f"unknown relation {rel!r}")

    def between(self, a: str, b: str, c: str) -> bool:
        """``a`` lies between landmarks ``b`` and ``c``: on the segment's middle part, close to it."""
        if not (self.same_place(a, b) and self.same_place(a, c)) or b == c:
            return False
        na, nb, nc = self.nodes[a], self.nodes[b], self.nodes[c]
        sx, sy = nc.x - nb.x, nc.y - nb.y
        seg2 = sx * sx + sy * sy
        if seg2 < (2 * MARGIN) ** 2:
            return False
        t = ((na.x - nb.x) * sx + (na.y - nb.y) * sy) / seg2
        px, py = nb.x + t * sx, nb.y + t * sy
        return 0.2 < t < 0.8 and math.hypot(na.x - px, na.y - py) < 0.25 * math.sqrt(seg2)

    # ------------------------------------------------------------------ positions
    def position_holders(self, position: str, group: list[str]) -> set[str]:
        """Members of ``group`` (objects of one source) that ``position`` picks out."""
        if not group:
            return set()
        nodes = [self.nodes[i] for i in group]
        if position in ("leftmost", "rightmost", "frontmost", "backmost"):
            key = {"leftmost": lambda n: n.x, "rightmost": lambda n: -n.x,
                   "frontmost": lambda n: n.y, "backmost": lambda n: -n.y}[position]
            best = min(key(n) for n in nodes)
            return {n.object_id for n in nodes if key(n) - best < MARGIN}
        src = self.sources[nodes[0].source_id]
        cx, cy, hx, hy = self._source_rect(src, nodes[0].surface_id)
        if position == "middle":
            d = {n.object_id: math.hypot(n.x - cx, n.y - cy) for n in nodes}
            best = min(d.values())
            if best > 0.35 * min(hx, hy):
                return set()
            return {i for i, v in d.items() if v - best < MARGIN}
        if position == "corner":
            return {n.object_id for n in nodes
                    if abs(n.x - cx) > 0.55 * hx and abs(n.y - cy) > 0.55 * hy}
        raise ValueError(f"unknown position {position!r}")

    def _source_rect(self, src: dict, surface_id: str) -> tuple[float, float, float, float]:
        """World centre and half extents of the support surface (recorded by scenegen)."""
        for surf in src.get("surfaces", []):
            if surf["surface_id"] == surface_id and "center" in surf:
                return (*surf["center"], *surf["half"])
        # Records without surface geometry (e.g. imported data): the members' bounding frame.
        members = [n for n in self.nodes.values() if n.source_id == src["source_id"]
                   and n.surface_id == surface_id]
        xs = [n.x for n in members]
        ys = [n.y for n in members]
        return ((min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2,
                max(0.05, (max(xs) - min(xs)) / 2), max(0.05, (max(ys) - min(ys)) / 2))
