"""Phrases of phrasing v2 (``realise_v2.py``): places, the target's noun phrase, landmarks and
distractors, each said only where the scene makes it true.

What is said beyond the frame (``ctx.mentions``: a region, a surface, a shape or part word, a
pose, a distractor) is true of every candidate the frame fits, so an extra never makes an
ambiguous frame's text unique.  A shape word replaces the category noun only when the resolver,
with the shape word's own extension in place of the category, still finds exactly the frame's
candidates.
"""
from __future__ import annotations

import numpy as np

from . import lexicon as lx
from .frames import Frame, Ref, resolve, resolve_ref
from .graph import SceneGraph
from .realise import BOX_WORDS, NOUNS, SIZE_WORDS, _pick

REL_WORDS = {"left_of": ["to the left of", "just left of", "on the left of"],
             "right_of": ["to the right of", "just right of", "on the right of"],
             "in_front_of": ["in front of", "just in front of"],
             "behind": ["behind", "just behind", "right behind"],
             "next_to": ["next to", "right next to", "beside", "right beside"],
             "near": ["near", "close to", "not far from"]}
# Seen from the ceiling, "in front" (towards the robot) is lower in the image: people say below.
BOX_VIEW_REL = {"in_front_of": ["just below", "below"], "behind": ["just above", "above"]}
EXTREME_POST = {"leftmost": "furthest to the left", "rightmost": "furthest to the right",
                "frontmost": "nearest the front", "backmost": "furthest back"}


class Ctx:
    """What one realisation knows and what it has said so far."""

    def __init__(self, frame: Frame, scene: dict, graph: SceneGraph, fits: set[str],
                 target: str, rng: np.random.Generator):
        self.frame, self.scene, self.graph, self.rng = frame, scene, graph, rng
        self.fits, self.target = fits, target
        self.objs = {o["object_id"]: o for o in scene["objects"]}
        self.sources = {s["source_id"]: s for s in scene["sources"]}
        self.tags: set[str] = set()
        self.mentions: dict = {}
        self.head_accept = lambda n: n.category == frame.category

    def chance(self, p: float) -> bool:
        return self.rng.uniform() < p

    def pick(self, options):
        return _pick(self.rng, options)

    def all_fits(self, test) -> bool:
        """A statement may be added only when it is true of every candidate the frame fits."""
        return all(test(self.objs[i]) for i in self.fits)


# --------------------------------------------------------------------------- places
def source_np(ctx: Ctx, source: str, surface: str | None) -> tuple[str, str]:
    """(preposition, noun phrase): ("in", "the top left bin"), ("on top of", "the black
    cabinet"), ("on", "the upper shelf of the wooden bookcase")."""
    src = ctx.sources[source]
    if src["kind"] == "box":
        pos = ctx.pick(BOX_WORDS.get(source, [src["name"].removesuffix(" box")]))
        return "in", f"the {pos} {ctx.pick(lx.BOX_NOUNS)}"
    surf = next((s for s in src.get("surfaces", []) if s["surface_id"] == surface), None)
    row = surf and ctx.pick(lx.SURFACE_WORDS.get(surf["name"], [surf["name"]]))
    kinds = lx.KIND_WORDS.get(src["kind"], [src["kind"]])
    if row and "shelf" in row:  # not "the upper shelf of the white shelf"
        kinds = [k for k in kinds if k != "shelf"] or kinds
    material = src.get("material")
    name = f"{ctx.pick(lx.MATERIAL_WORDS.get(material, [material]))} {ctx.pick(kinds)}" \
        if material else src["name"]
    if surf is None:
        return "on", f"the {name}"
    if surf["name"] == "top":
        return "on top of", f"the {name}"
    return "on", f"the {row} of the {name}"


def dest_phrase(ctx: Ctx, dest: str, put: str) -> tuple[str, str]:
    """(prepositional phrase, noun phrase) for the destination, fitting the verb ``put``."""
    src = ctx.sources[dest]
    _, np_ = source_np(ctx, dest, None)
    if src["kind"] == "box":
        into = put in ("put", "pop", "drop") and ctx.chance(0.5)
        return f"{'into' if into else 'in'} {np_}", np_
    tops = any(s["name"] == "top" for s in src.get("surfaces", []))
    return f"{'on top of' if tops and ctx.chance(0.4) else 'on'} {np_}", np_


def _region(ctx: Ctx, corner_only: bool = False) -> str | None:
    """A region key true of every candidate (None when there is none to say)."""
    keys = set.intersection(*(lx.regions(ctx.graph, ctx.objs[i]) for i in sorted(ctx.fits)))
    if corner_only:
        keys = {k for k in keys if k.endswith("_corner")}
    if not keys:
        return None
    ranked = sorted(keys, key=lambda k: (not k.endswith("_corner"), not k.startswith("against"), k))
    # Prefer the most specific region people name, but not always.
    return ranked[0] if ctx.chance(0.6) else ctx.pick(ranked)


def place(ctx: Ctx) -> dict | None:
    """The frame's source (with its surface, a frame position in or on it, and maybe a region
    as an extra) as parts: prep, np and an optional region phrase before it."""
    f = ctx.frame
    if f.source is None:
        return None
    surface = f.surface
    t = ctx.objs[ctx.target]
    if surface is None and ctx.sources[f.source]["kind"] != "box" and ctx.chance(0.6) \
            and ctx.all_fits(lambda o: o.get("surface_id") == t.get("surface_id")):
        surface = t.get("surface_id")  # saying the shelf row people see; true of every fit
        ctx.mentions["surface"] = surface
    prep, np_ = source_np(ctx, f.source, surface)
    is_box = ctx.sources[f.source]["kind"] == "box"
    region = None
    if f.position in ("middle", "corner"):
        key = _region(ctx, corner_only=True) if f.position == "corner" else None
        if key is not None and ctx.chance(0.7):
            region = ctx.pick(lx.region_phrases(key, is_box))
            ctx.mentions["region"] = key
            ctx.tags.add("in_surface_position")
        else:
            region = "in the middle" if f.position == "middle" else "in the corner"
        ctx.tags.add("position")
    elif ctx.chance(0.55):
        key = _region(ctx)
        if key is not None and not (f.position and _clashes(f.position, key)):
            region = ctx.pick(lx.region_phrases(key, is_box))
            ctx.mentions["region"] = key
            ctx.tags.add("in_surface_position")
    ctx.tags.add("source")
    return {"prep": prep, "np": np_, "region": region, "box": is_box}


def _clashes(position: str, key: str) -> bool:
    """"the leftmost mug ... on the right side" is true but reads as a contradiction."""
    side = {"leftmost": "right", "rightmost": "left", "frontmost": "back", "backmost": "front"}
    return side.get(position, "-") in key


def place_text(p: dict, style: str = "inline") -> str:
    """"in the front left corner of the top left bin", "on top of the black cabinet, at the
    back", or the bare source phrase."""
    src = f"{p['prep']} {p['np']}"
    if not p["region"]:
        return src
    if style == "after":
        return f"{src}, {p['region']}"
    if p["prep"] == "on top of" or (not p["box"] and " of " not in p["np"]):
        # "in the middle of the black cabinet" would read as inside it
        return f"{p['region']} {src}"
    return f"{p['region']} of {p['np']}"


# --------------------------------------------------------------------------- the object
def _colour_word(ctx: Ctx, colour: str) -> str:
    u = ctx.rng.uniform()
    cat = ctx.frame.category
    if u < 0.1 and cat in lx.ACCENT:
        ctx.tags.add("color_variant")
        ctx.mentions["color_word"] = f"{colour}-and-{lx.ACCENT[cat]}"
        return ctx.mentions["color_word"]
    if u < 0.35:
        ctx.tags.add("color_variant")
        ctx.mentions["color_word"] = ctx.pick(lx.COLOR_VARIANTS[colour])
        return ctx.mentions["color_word"]
    return colour


def _shape_choice(ctx: Ctx, rate: float):
    """(noun, adjectives, accept) replacing the category noun, or None when no shape word keeps
    the instruction as identifying as its frame; ``accept`` is the shape word's extension."""
    f, t = ctx.frame, ctx.objs[ctx.target]
    if f.size is not None or not ctx.chance(rate):
        return None  # sizes are relative to a category, so "the small stick" would mean another
    adjs = sorted(a for a in lx.shape_adjectives(t) if ctx.all_fits(
        lambda o, a=a: a in lx.shape_adjectives(o)))
    options = [(n, ()) for n in lx.shape_nouns(t)]
    options += [(n, (a,)) for n in lx.shape_nouns(t) for a in adjs]
    options += [(lx.GENERIC_NOUN, (a,)) for a in adjs]
    ctx.rng.shuffle(options)
    for noun, chosen in options:
        def accept(n, noun=noun, chosen=chosen):
            return lx.fits_shape(ctx.objs[n.object_id], noun, chosen)
        if resolve(f, ctx.graph, accept) == ctx.fits:
            return noun, list(chosen), accept
    return None


def head(ctx: Ctx, shape_rate: float) -> tuple[list[str], str, list[str]]:
    """(pre-modifiers, noun, post-modifiers) of the target's noun phrase."""
    f, t = ctx.frame, ctx.objs[ctx.target]
    pre: list[str] = []
    post: list[str] = []
    extreme_post = None
    if f.position in EXTREME_POST:
        if ctx.chance(0.7):
            pre.append(f.position)
        else:
            extreme_post = EXTREME_POST[f.position]
        ctx.tags.add("position")
    shape = _shape_choice(ctx, shape_rate)
    adjs: list[str] = []
    if shape is not None:
        noun, adjs, ctx.head_accept = shape
        ctx.tags.add("shape")
        ctx.mentions["shape"] = {"noun": noun, "adjectives": adjs, "replaces_category": True}
    else:
        nouns = NOUNS[f.category]
        noun = nouns[0]
        if len(nouns) > 1 and ctx.chance(0.3):
            noun = ctx.pick(nouns[1:])
            ctx.tags.add("category_synonym")
        shared = sorted(a for a in lx.shape_adjectives(t) if ctx.all_fits(
            lambda o, a=a: a in lx.shape_adjectives(o)))
        if f.size is not None:  # "the tiny large lego", "the little long bottle" jar
            shared = [a for a in shared if a in ("flat", "thin")]
        if shared and ctx.chance(0.3):
            adjs = [ctx.pick(shared)]
            ctx.mentions["shape"] = {"noun": None, "adjectives": adjs, "replaces_category": False}
            ctx.tags.add("appearance")
    if f.size:
        pre.append(ctx.pick(SIZE_WORDS[f.size]))
        ctx.tags.add("size")
    pre += adjs
    if f.color:
        pre.append(_colour_word(ctx, f.color))
        ctx.tags.add("color")
    if f.not_color:
        post.insert(0, ctx.pick([f"that isn't {f.not_color}", f"which is not {f.not_color}",
                                 f"that's not {f.not_color}"]))
        ctx.tags.add("negation")
    if " with " not in f" {noun} " and f.category in lx.PARTS and ctx.chance(0.25):
        post.append(ctx.pick(lx.PARTS[f.category]))
        ctx.mentions["part"] = post[-1]
        ctx.tags.add("appearance")
    pose = lx.pose_of(t)
    if pose and "tall" not in adjs and ctx.all_fits(lambda o: lx.pose_of(o) == pose) \
            and ctx.chance(0.2):
        post.append(ctx.pick(["standing up", "standing upright"] if pose == "standing"
                             else ["lying down", "lying on its side"]))
        ctx.mentions["pose"] = pose
        ctx.tags.add("appearance")
    if extreme_post:  # after the parts: "the mug with a handle furthest to the left"
        post.append(extreme_post)
    return pre, noun, post


def ref_phrase(ctx: Ctx, ref: Ref) -> str:
    words = ["the"]
    if ref.size:
        words.append(ctx.pick(SIZE_WORDS[ref.size]))
    if ref.color:
        words.append(ref.color)
    nouns = NOUNS[ref.category]
    words.append(ctx.pick(nouns) if ctx.chance(0.25) else nouns[0])
    return " ".join(words)


def relation_text(ctx: Ctx) -> str | None:
    f = ctx.frame
    if f.relation is None:
        return None
    ctx.tags.add("landmark")
    if f.relation == "between":
        a, b = f.landmarks
        return f"{ctx.pick(['between', 'in between'])} {ref_phrase(ctx, a)} and {ref_phrase(ctx, b)}"
    words = list(REL_WORDS[f.relation])
    if ctx.scene["layout"] == "boxes":
        words += BOX_VIEW_REL.get(f.relation, [])
    return f"{ctx.pick(words)} {ref_phrase(ctx, f.landmarks[0])}"


# --------------------------------------------------------------------------- distractors
def _rel_to_it(ctx: Ctx, rel: str) -> str:
    words = {"behind": ["behind it"], "in_front_of": ["in front of it"],
             "left_of": ["to its left", "left of it"], "right_of": ["to its right", "right of it"],
             "next_to": ["next to it", "beside it"]}[rel]
    if ctx.scene["layout"] == "boxes":
        words += {"in_front_of": ["below it"], "behind": ["above it"]}.get(rel, [])
    return ctx.pick(words)


def distractor(ctx: Ctx) -> tuple[str, str, dict] | None:
    """(inline phrase, sentence, mention) naming an object that is not the target: one like it
    elsewhere ("not the one in the other bin"), or a confusable neighbour ("not the sponge
    behind it").  Never a candidate the frame fits, never one of its landmarks."""
    g, f = ctx.graph, ctx.frame
    t = g.nodes[ctx.target]
    marks = set().union(*(resolve_ref(r, g) for r in f.landmarks)) if f.landmarks else set()
    places = {(g.nodes[i].source_id, g.nodes[i].surface_id) for i in ctx.fits}
    options = []
    for d_id, d in g.nodes.items():
        if d_id in ctx.fits or d_id in marks:
            continue
        if ctx.head_accept(d) and (d.source_id, d.surface_id) not in places:
            options.append((d_id, "source"))
        if d.category == t.category or d.color == t.color:
            rels = [r for r in ("behind", "in_front_of", "left_of", "right_of", "next_to")
                    if all(g.relation(r, d_id, i) for i in ctx.fits)]
            if rels:
                options.append((d_id, ctx.pick(rels)))
    if not options:
        return None
    d_id, via = ctx.pick(options)
    d = g.nodes[d_id]
    mention = {"object_id": d_id, "via": via}
    if via == "source":
        # The target's own colour only when every fit has it: it would narrow an ambiguous frame.
        shared = len({g.nodes[i].color for i in ctx.fits}) == 1
        colour = f.color or (t.color if shared and ctx.chance(0.5) else None)
        desc = "one" if colour is None else (
            f"other {colour} one" if d.color == colour else f"{d.color} one")
        same_source = d.source_id in {g.nodes[i].source_id for i in ctx.fits}
        prep, np_ = source_np(ctx, d.source_id, d.surface_id if same_source or ctx.chance(0.3)
                              else None)
        alike = {n.source_id for n in g.nodes.values() if ctx.head_accept(n)}
        if ctx.sources[d.source_id]["kind"] == "box" and len(alike) == 2 and not same_source \
                and ctx.chance(0.5):
            np_ = f"the other {ctx.pick(lx.BOX_NOUNS)}"
        where = f"{prep} {np_}"
        return (f"not the {desc} {where}",
                ctx.pick([f"the {desc} {where} isn't the one I mean",
                          f"not the {desc} {where}, though",
                          f"there's another one {where}, but not that one"]), mention)
    noun = NOUNS[d.category][0]
    desc = f"{d.color} {noun}" if ctx.chance(0.5) else noun
    if d.category == t.category and d.color not in {g.nodes[i].color for i in ctx.fits}:
        desc = ctx.pick([desc, f"{d.color} one"])
    rel = _rel_to_it(ctx, via)
    return (f"not the {desc} {rel}",
            ctx.pick([f"not the {desc} {rel}", f"the {desc} {rel} is something else",
                      f"leave the {desc} {rel} where it is"]), mention)


def plain_place(ctx: Ctx) -> dict | None:
    """The source as the frame says it and nothing more (short instructions)."""
    f = ctx.frame
    if f.source is None:
        return None
    prep, np_ = source_np(ctx, f.source, f.surface)
    region = None
    if f.position in ("middle", "corner"):
        region = "in the middle" if f.position == "middle" else "in the corner"
        ctx.tags.add("position")
    ctx.tags.add("source")
    return {"prep": prep, "np": np_, "region": region,
            "box": ctx.sources[f.source]["kind"] == "box"}


def noun_phrase(pre: list[str], noun: str, post: list[str], det: str = "the") -> str:
    body = " ".join([*pre, noun])
    return " ".join([lx.article(body) if det == "a" else f"{det} {body}", *post])
