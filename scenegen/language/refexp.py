"""Referring-expression generation in the style of Dale & Reiter's incremental algorithm.

Attributes are tried in a preference order (category always, then colour, size, source,
position, landmark relation); one is added only if it rules out a distractor, and the loop stops
as soon as the frame fits the target alone.  Three styles:

- ``minimal``: the incremental result;
- ``over``: plus one or two true attributes it did not need (people over-specify colour and
  source a lot);
- ``ambiguous``: a needed attribute dropped again, so two or more candidates fit.

Negation ("the mug that is not yellow") replaces a colour when every remaining distractor shares
one colour the target lacks.
"""
from __future__ import annotations

import numpy as np

from .frames import POSITIONS, Frame, Ref, resolve, resolve_ref
from .graph import SceneGraph


# Speakers differ in what they reach for first; each order is one kind of speaker.
PREFERENCE_ORDERS = [
    ("color", "size", "source", "position", "relation"),  # attributes first (the classic IA)
    ("source", "color", "size", "position", "relation"),  # "in the top left box, the ..."
    ("relation", "color", "size", "source", "position"),  # landmark-minded
    ("source", "position", "color", "size", "relation"),  # "the leftmost ... in the ... box"
]
ORDER_WEIGHTS = [0.4, 0.2, 0.22, 0.18]


def minimal_ref(graph: SceneGraph, landmark: str) -> Ref | None:
    """The shortest category/colour/size description that fits the landmark alone."""
    n = graph.nodes[landmark]
    for ref in (Ref(n.category), Ref(n.category, n.color), Ref(n.category, size=n.size),
                Ref(n.category, n.color, n.size)):
        if resolve_ref(ref, graph) == {landmark}:
            return ref
    return None


def _relation_options(graph: SceneGraph, frame: Frame, target: str) -> list[Frame]:
    options = []
    others = [i for i in graph.ids() if graph.same_place(target, i)]
    refs = {i: minimal_ref(graph, i) for i in others}
    for m in others:
        if refs[m] is None:
            continue
        for rel in ("left_of", "right_of", "in_front_of", "behind", "next_to", "near"):
            if graph.relation(rel, target, m):
                options.append(frame.with_(relation=rel, landmarks=(refs[m],)))
    for a in others:
        for b in others:
            if a < b and refs[a] and refs[b] and graph.between(target, a, b):
                options.append(frame.with_(relation="between", landmarks=(refs[a], refs[b])))
    return [f for f in options if resolve(f, graph) == {target}]


def _position_options(graph: SceneGraph, frame: Frame, target: str) -> list[Frame]:
    n = graph.nodes[target]
    base = frame.with_(source=n.source_id, surface=frame.surface)
    out = []
    for pos in POSITIONS:
        f = base.with_(position=pos)
        if resolve(f, graph) == {target}:
            out.append(f)
    return out


def describe(graph: SceneGraph, target: str, rng: np.random.Generator, style: str = "minimal",
             negation_rate: float = 0.35) -> Frame:
    """A frame for ``target``; check uniqueness with ``resolve(frame, graph) == {target}``."""
    frame = Frame(graph.nodes[target].category)
    order = list(PREFERENCE_ORDERS[int(rng.choice(len(PREFERENCE_ORDERS), p=ORDER_WEIGHTS))])
    steps: list[str] = []
    for attr in order:
        fits = resolve(frame, graph)
        if fits == {target}:
            break
        candidate = _extend(graph, frame, target, attr, fits, rng, negation_rate)
        if candidate is not None and len(resolve(candidate, graph)) < len(fits):
            frame = candidate
            steps.append(attr)
    if style == "over":
        frame = _overspecify(graph, frame, target, rng)
    elif style == "ambiguous":
        frame = _underspecify(graph, frame, target, steps, rng)
    return frame


def _extend(graph, frame: Frame, target: str, attr: str, fits: set[str], rng, negation_rate):
    n = graph.nodes[target]
    if attr == "color":
        rivals = [graph.nodes[i] for i in fits - {target}]
        # "not the red one": a colour every rival shows and the target does not (with one
        # colour an object, as in world v1: the rivals all share one colour)
        shared = set.intersection(*(set(r.colors) for r in rivals)) if rivals else set()
        options = sorted(c for c in shared if not n.shows(c))
        if options and rng.uniform() < negation_rate:
            return frame.with_(not_color=options[0] if len(options) == 1
                               else options[int(rng.integers(len(options)))])
        # A two-tone target is named by the colour that leaves the fewest rivals.
        best = min(n.colors, key=lambda c: sum(r.shows(c) for r in rivals))
        return frame.with_(color=best)
    if attr == "size":
        return frame.with_(size=n.size)
    if attr == "source":
        f = frame.with_(source=n.source_id)
        rivals = resolve(f, graph) - {target}
        if any(graph.nodes[i].surface_id != n.surface_id for i in rivals) or (
                graph.layout == "room" and rng.uniform() < 0.3):
            f = f.with_(surface=n.surface_id)
        return f
    if attr == "position":
        options = _position_options(graph, frame, target)
        return options[int(rng.integers(len(options)))] if options else None
    if attr == "relation":
        options = _relation_options(graph, frame, target)
        return options[int(rng.integers(len(options)))] if options else None
    raise ValueError(attr)


def any_colour(n, rng) -> str:
    """One colour the object shows; a draw only for two-tone objects (v1 draws none)."""
    return n.colors[int(rng.integers(len(n.colors)))] if len(n.colors) > 1 else n.color


def _overspecify(graph: SceneGraph, frame: Frame, target: str, rng) -> Frame:
    """Add true attributes the frame did not need: each stays true of the target, so a unique
    frame stays unique."""
    n = graph.nodes[target]
    if frame.color is None and frame.not_color is None and rng.uniform() < 0.6:
        frame = frame.with_(color=any_colour(n, rng))
    if frame.source is None and rng.uniform() < 0.7:
        frame = frame.with_(source=n.source_id)
    if frame.size is None and rng.uniform() < 0.25:
        frame = frame.with_(size=n.size)
    if frame.position is None and frame.relation is None and rng.uniform() < 0.15:
        options = _position_options(graph, frame, target)
        if options:
            frame = options[int(rng.integers(len(options)))]
    if frame.relation is None and frame.position is None and rng.uniform() < 0.35:
        options = _relation_options(graph, frame, target)
        if options:
            frame = options[int(rng.integers(len(options)))]
    return frame


def _underspecify(graph: SceneGraph, frame: Frame, target: str, steps: list[str], rng) -> Frame:
    """Drop needed attributes until at least two candidates fit (when that is possible)."""
    drops = {"color": {"color": None, "not_color": None}, "size": {"size": None},
             "source": {"source": None, "surface": None, "position": None},
             "position": {"position": None}, "relation": {"relation": None, "landmarks": ()}}
    for attr in rng.permutation(steps) if steps else []:
        loose = frame.with_(**drops[str(attr)])
        if len(resolve(loose, graph)) >= 2:
            return loose
    return frame


def people_overspecify(graph: SceneGraph, frame: Frame, target: str, rng, style: str) -> Frame:
    """Phrasing v2: people name the colour and the place almost always, and often a neighbour,
    whether or not they are needed.  Attributes added stay true of the target; an ambiguous
    frame gets one only while two or more candidates still fit it."""
    n = graph.nodes[target]

    def keep(f: Frame) -> bool:
        return style != "ambiguous" or len(resolve(f, graph)) >= 2

    if frame.color is None and frame.not_color is None and rng.uniform() < 0.7:
        f = frame.with_(color=any_colour(n, rng))
        frame = f if keep(f) else frame
    if frame.source is None and rng.uniform() < 0.8:
        f = frame.with_(source=n.source_id)
        frame = f if keep(f) else frame
    if style != "ambiguous" and frame.relation is None and frame.position is None \
            and rng.uniform() < 0.2:
        options = _relation_options(graph, frame, target)
        if options:
            frame = options[int(rng.integers(len(options)))]
    return frame
