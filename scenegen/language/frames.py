"""Semantic frames of fetching instructions, and the symbolic resolver that interprets them.

A frame is what an instruction asserts about its target: category, colour (or a colour it is
not), size, source (and surface), a position within the source, or a relation to landmarks.
``resolve(frame, graph)`` returns every candidate the frame fits; an instruction identifies its
target uniquely exactly when that set is {target}.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

from .graph import SceneGraph

RELATIONS = ("left_of", "right_of", "in_front_of", "behind", "next_to", "near", "between")
POSITIONS = ("leftmost", "rightmost", "frontmost", "backmost", "middle", "corner")


@dataclass(frozen=True)
class Ref:
    """A landmark's own description: it must fit the landmark alone (checked by the generator)."""

    category: str
    color: str | None = None
    size: str | None = None


@dataclass(frozen=True)
class Frame:
    category: str
    color: str | None = None
    not_color: str | None = None
    size: str | None = None
    source: str | None = None
    surface: str | None = None
    position: str | None = None
    relation: str | None = None
    landmarks: tuple[Ref, ...] = field(default_factory=tuple)
    destination: str | None = None  # where to put it: never part of the reference

    def __post_init__(self):
        if self.position is not None and (self.position not in POSITIONS or self.source is None):
            raise ValueError(f"position {self.position!r} needs a known position and a source")
        if self.relation is not None:
            need = 2 if self.relation == "between" else 1
            if self.relation not in RELATIONS or len(self.landmarks) != need:
                raise ValueError(f"relation {self.relation!r} needs {need} landmark(s)")
        if self.surface is not None and self.source is None:
            raise ValueError("a surface needs its source")

    def with_(self, **changes) -> "Frame":
        d = {**asdict(self), **changes}
        d["landmarks"] = tuple(r if isinstance(r, Ref) else Ref(**r) for r in d["landmarks"])
        return Frame(**d)

    def to_dict(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if v not in (None, ())}
        if self.landmarks:
            d["landmarks"] = [{k: v for k, v in asdict(r).items() if v is not None}
                              for r in self.landmarks]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Frame":
        d = dict(d)
        d["landmarks"] = tuple(Ref(**r) for r in d.get("landmarks", ()))
        return cls(**d)


def resolve_ref(ref: Ref, graph: SceneGraph) -> set[str]:
    return {i for i, n in graph.nodes.items()
            if n.category == ref.category and (ref.color is None or n.shows(ref.color))
            and ref.size in (None, n.size)}


def resolve(frame: Frame, graph: SceneGraph, accept=None) -> set[str]:
    """Every candidate the frame fits.  Position applies last, within the source.

    ``accept(node)``, when given, stands in for the category test: an instruction that calls the
    target by a shape word ("the green stick") is checked with the shape word's own extension.
    """
    out = set()
    for i, n in graph.nodes.items():
        if (n.category != frame.category) if accept is None else not accept(n):
            continue
        if frame.color is not None and not n.shows(frame.color):
            continue
        if frame.not_color is not None and n.shows(frame.not_color):
            continue
        if frame.size is not None and n.size != frame.size:
            continue
        if frame.source is not None and n.source_id != frame.source:
            continue
        if frame.surface is not None and n.surface_id != frame.surface:
            continue
        out.add(i)
    if frame.relation == "between":
        firsts, seconds = (resolve_ref(r, graph) for r in frame.landmarks)
        out = {i for i in out if any(graph.between(i, b, c) for b in firsts for c in seconds)}
    elif frame.relation is not None:
        marks = resolve_ref(frame.landmarks[0], graph)
        out = {i for i in out if any(graph.relation(frame.relation, i, m) for m in marks)}
    if frame.position is not None:
        groups: dict[tuple[str, str], list[str]] = {}
        for i in sorted(out):
            n = graph.nodes[i]
            groups.setdefault((n.source_id, n.surface_id), []).append(i)
        out = set().union(*(graph.position_holders(frame.position, g) for g in groups.values()))
    return out
