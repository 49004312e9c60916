"""Words people use for these scenes that the v1 templates lack, each tied to what makes it true.

Everything here is computed from the scene record alone: shape words from an object's category
and its recorded ``extent`` (and ``orientation`` for its pose), colour variants from its palette
colour, box and furniture words from the source record, and positions inside a box or on a
surface from the object's position relative to the surface rectangle that ``SceneGraph`` uses.
The phrasing-v2 realiser (``realise_v2.py``) only says a word from here when its test holds, so
the tests can recompute every statement from positions and extents.
"""
from __future__ import annotations

# --------------------------------------------------------------------------- shape
# Extent-derived adjectives, on the sorted extent a >= b >= c (metres).  They do not depend on
# how the object lies, except "tall", which needs the long axis to point up.
LONG_RATIO, LONG_MIN = 2.2, 0.07  # a/b and a: a jenga block or a marker, not a domino
THIN_RATIO = 0.25  # b/a: marker-like
FLAT_RATIO = 0.45  # c/b: a book, a domino, a remote
TINY_MAX = 0.045  # a: a small lego brick, a small cube
TALL_RATIO = 1.5  # world vertical extent over the larger horizontal one
LYING_RATIO = 0.7  # vertical over the larger horizontal one, for a long object lying down

# Nouns people use for an object's shape instead of its category.  The first element is the
# noun; the second, the adjectives the object must have for it ("stick" only when long).
# Category nouns of other categories are left out ("cup" for a mug would name another kind).
# A noun is listed under every category people would use it for, since its extension decides
# whether "the green stick" still picks out the target alone.
_ANY = frozenset()


class _ShapeNouns(dict):
    """World v1's shape nouns as listed; a category only world v2's catalogue holds gets the
    nouns its catalogue shape words imply (scenegen/assets/categories.toml), each with the
    geometric adjectives it needs, so that its extension is checked as v1's are."""

    def __missing__(self, category: str) -> list[tuple[str, frozenset]]:
        try:
            from ..assets.catalogue import category_table
            words = category_table().get(category, {}).get("shape", [])
        except ImportError:
            words = []
        nouns = [n for w in words for n in SHAPE_WORD_NOUNS.get(w, [])]
        self[category] = list(dict.fromkeys(nouns))
        return self[category]


SHAPE_WORD_NOUNS = {  # catalogue shape word -> shape nouns (and what each needs of the object)
    "box-shaped": [("rectangular thing", _ANY)], "cubic": [("cube", _ANY)],
    "cylindrical": [("cylinder", _ANY)], "round": [("round thing", _ANY)],
    "spherical": [("sphere", _ANY), ("round thing", _ANY)],
    "long": [("stick", frozenset({"long"})), ("bar", frozenset({"long"}))],
    "thin": [("rod", frozenset({"long", "thin"}))], "flat": [("slab", frozenset({"flat"}))],
    "bottle-shaped": [("bottle-shaped thing", _ANY)],
    "with a handle": [("thing with a handle", _ANY)], "squeezy": [("squeezy thing", _ANY)],
    "studded": [("studded piece", _ANY)], "with wheels": [("thing with wheels", _ANY)],
    "with a spout": [("thing with a spout", _ANY)], "with wings": [("thing with wings", _ANY)],
    "with a stem": [("thing with a stem", _ANY)],
}
SHAPE_NOUNS: dict[str, list[tuple[str, frozenset]]] = _ShapeNouns({
    "mug": [("thing with a handle", _ANY)],
    "duck": [("bath toy", _ANY), ("toy", _ANY)],
    "teddy_bear": [("stuffed toy", _ANY), ("stuffed animal", _ANY), ("fluffy toy", _ANY),
                   ("toy", _ANY)],
    "lego_brick": [("studded piece", _ANY), ("brick", _ANY), ("piece", _ANY)],
    "jenga_block": [("bar", frozenset({"long"})), ("stick", frozenset({"long"})),
                    ("strip", frozenset({"long"})), ("piece", _ANY), ("rectangular thing", _ANY)],
    "domino": [("tile", frozenset({"flat"})), ("chip", frozenset({"flat"})), ("piece", _ANY)],
    "block": [("cube", _ANY), ("square piece", _ANY), ("piece", _ANY)],
    "bottle": [("thing with a cap", _ANY), ("cylinder", _ANY)],
    "can": [("cylinder", _ANY)],
    "carton": [("packet", _ANY), ("rectangular thing", _ANY)],
    "cup": [("tumbler", _ANY), ("cylinder", _ANY)],
    "tube": [("tube-shaped thing", _ANY), ("squeezy thing", _ANY), ("thing with a cap", _ANY)],
    "sponge": [("pad", _ANY), ("scrubber", _ANY), ("slab", frozenset({"flat"})),
               ("squeezy thing", _ANY), ("rectangular thing", _ANY)],
    "book": [("slab", frozenset({"flat"})), ("board", frozenset({"flat"})),
             ("rectangular thing", _ANY)],
    "ball": [("sphere", _ANY), ("round thing", _ANY), ("toy", _ANY)],
    "glue_stick": [("cylinder", _ANY), ("stick", frozenset({"long"})),
                   ("tube-shaped thing", _ANY), ("thing with a cap", _ANY)],
    "marker": [("pen", _ANY), ("stick", frozenset({"long"})), ("rod", frozenset({"long", "thin"})),
               ("tube-shaped thing", _ANY), ("thing with a cap", _ANY)],
    "tissue_box": [("rectangular thing", _ANY), ("packet", _ANY)],
    "remote": [("studded strip", frozenset({"long"})), ("bar", frozenset({"long"})),
               ("strip", frozenset({"long"})), ("clicker", _ANY), ("rectangular thing", _ANY)],
})
GENERIC_NOUN = "thing"  # fits every category; used only with an adjective

# Parts every object of a category has, whatever its colour (accents of random colour are not
# recorded, so they are never named: "with a cap", not "with the white cap").
PARTS = {
    "mug": ["with a handle"], "can": ["with the silver lid", "with a silver top"],
    "book": ["with cream pages", "with the pages showing"],
    "bottle": ["with a cap", "with a screw cap"], "tube": ["with a cap on one end"],
    "glue_stick": ["with a cap"], "marker": ["with a cap", "with its cap"],
    "remote": ["with buttons on it", "with a row of buttons"],
    "sponge": ["with a scrubby side"], "tissue_box": ["with a slot on top"],
    "lego_brick": ["with studs on top"], "teddy_bear": ["with round ears"],
}
# A second colour that is always there: "the red-and-silver tin".
ACCENT = {"can": "silver", "book": "cream"}

# --------------------------------------------------------------------------- colour
# People's words for each palette colour as rendered (the palette word stays the usual one).
COLOR_VARIANTS = {
    "red": ["bright red", "dark red"], "orange": ["bright orange"],
    "yellow": ["bright yellow", "gold", "mustard"], "green": ["dark green", "bright green"],
    "blue": ["navy", "dark blue"], "purple": ["violet", "dark purple"],
    "pink": ["pale pink", "light pink"], "brown": ["dark brown"], "black": ["jet black"],
    "white": ["off-white", "cream"], "grey": ["silver", "light grey", "gray"],
}

# --------------------------------------------------------------------------- places
BOX_NOUNS = ["bin", "bin", "box", "tray", "container"]  # "bin" is what people say most
KIND_WORDS = {"shelf": ["shelf", "bookcase", "shelving unit"], "wagon": ["cart", "trolley", "wagon"],
              "cabinet": ["cabinet", "cupboard"], "table": ["table", "side table"], "bed": ["bed"],
              "box": ["box"],
              # world v2's furniture (scenegen/layouts/room_v2.py)
              "sofa": ["sofa", "couch", "settee"], "counter": ["counter", "kitchen counter", "worktop"],
              "desk": ["desk", "writing desk"], "sideboard": ["sideboard", "dresser", "low cabinet"]}
MATERIAL_WORDS = {"wooden": ["wooden", "brown", "wood"], "black": ["black", "dark"],
                  "grey": ["grey", "gray"], "metal": ["metal", "silver"], "white": ["white"],
                  "dark green": ["dark green", "green"], "navy": ["navy", "dark blue", "blue"],
                  "beige": ["beige", "cream"]}
SURFACE_WORDS = {  # by the surface name scenegen records
    "row": ["shelf"], "lower row": ["lower shelf", "bottom shelf"],
    "upper row": ["upper shelf", "top shelf"], "bottom row": ["bottom shelf", "lowest shelf"],
    "middle row": ["middle shelf"], "top row": ["top shelf", "highest shelf"],
    "second row": ["second shelf from the bottom"], "third row": ["third shelf from the bottom"],
    "lower tier": ["lower shelf", "bottom shelf", "lower tier"],
    "upper tier": ["upper shelf", "top shelf", "upper tier"],
    "seat": ["seat", "cushions"], "lower shelf": ["lower shelf", "shelf under the top"],
    "middle shelf": ["middle shelf", "open shelf"],
}

# In-surface regions: u, v are the position relative to the surface centre in half extents
# (-1 left/front edge, +1 right/back edge); "against" uses the gap between the object's world
# extent and the surface's edge.
CORNER = 0.55  # the resolver's "corner" threshold (graph.position_holders)
SIDE = 0.45
MIDDLE_U, MIDDLE_V = 0.3, 0.35
AGAINST_GAP = 0.012  # metres
BOX_REGION_WORDS = {
    "corner": ["in the {fb} {lr} corner"], "fb_words": {"front": ["front", "bottom"],
                                                       "back": ["back", "top", "far"]},
    "against_back": ["against the back wall", "up against the far wall", "along the top wall"],
    "against_front": ["against the front wall", "along the bottom wall"],
    "against_left": ["against the left wall", "up against the left side"],
    "against_right": ["against the right wall", "up against the right side"],
    "back": ["at the back", "towards the back", "near the top"],
    "front": ["at the front", "near the front", "towards the bottom"],
    "left": ["on the left side", "over on the left"], "right": ["on the right side", "over on the right"],
    "middle": ["in the middle", "right in the middle", "near the centre"],
}
FURNITURE_REGION_WORDS = {
    "corner": ["at the {fb} {lr} corner", "in the {fb} {lr} corner"],
    "fb_words": {"front": ["front"], "back": ["back"]},
    "against_back": ["right at the back", "pushed to the back"],
    "against_front": ["near the front edge", "right at the front edge"],
    "against_left": ["at the very left end", "right at the left edge"],
    "against_right": ["at the very right end", "right at the right edge"],
    "back": ["towards the back", "at the back"], "front": ["towards the front", "near the front"],
    "left": ["at the left end", "over on the left"], "right": ["at the right end", "over on the right"],
    "middle": ["in the middle"],
}


def _rotation(q) -> list[list[float]]:
    x, y, z, w = q
    return [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]


def world_half_extents(obj: dict) -> tuple[float, float, float] | None:
    """Half extents of the object's world axis-aligned box (its own box, rotated)."""
    if "extent" not in obj:
        return None
    half = [e / 2 for e in obj["extent"]]
    if "orientation" not in obj:
        return tuple(half)
    rot = _rotation(obj["orientation"])
    return tuple(sum(abs(rot[i][j]) * half[j] for j in range(3)) for i in range(3))


def shape_adjectives(obj: dict) -> set[str]:
    """long, thin, flat, tiny (from the extent) and tall (long axis up) where they hold."""
    if "extent" not in obj:
        return set()
    a, b, c = sorted(obj["extent"], reverse=True)
    out = set()
    if a / max(b, 1e-6) >= LONG_RATIO and a >= LONG_MIN:
        out.add("long")
        if b / a <= THIN_RATIO:
            out.add("thin")
    if c / max(b, 1e-6) <= FLAT_RATIO:
        out.add("flat")
    if a < TINY_MAX:
        out.add("tiny")
    pose = pose_of(obj)
    if pose == "standing":
        out.add("tall")
    return out


def pose_of(obj: dict) -> str | None:
    """"standing" (long axis vertical) or "lying" (a long object lying down), or None."""
    w = world_half_extents(obj)
    if w is None or "orientation" not in obj:
        return None
    a, b, _ = sorted(obj["extent"], reverse=True)
    horizontal = max(w[0], w[1])
    if w[2] >= TALL_RATIO * horizontal and a / max(b, 1e-6) >= 1.4:
        return "standing"
    if a / max(b, 1e-6) >= LONG_RATIO and w[2] <= LYING_RATIO * horizontal:
        return "lying"
    return None


def shape_nouns(obj: dict) -> list[str]:
    """The shape nouns of ``obj``'s category whose adjectives it has."""
    adj = shape_adjectives(obj)
    return [noun for noun, needs in SHAPE_NOUNS[obj["category"]] if needs <= adj]


def fits_shape(obj: dict, noun: str, adjectives) -> bool:
    """Would a person call ``obj`` "the <adjectives> <noun>"?  (colour and place aside)"""
    if not set(adjectives) <= shape_adjectives(obj):
        return False
    return noun == GENERIC_NOUN or noun in shape_nouns(obj)


# --------------------------------------------------------------------------- regions
def surface_rect(graph, obj: dict):
    """The surface rectangle (cx, cy, hx, hy) when the scene records its geometry, else None:
    the members' bounding frame that SceneGraph falls back on says nothing about walls."""
    src = graph.sources[obj["source_id"]]
    surface = obj.get("surface_id", "inside")
    if not any(s["surface_id"] == surface and "center" in s for s in src.get("surfaces", [])):
        return None
    return graph._source_rect(src, surface)


def regions(graph, obj: dict) -> set[str]:
    """Every region key true of ``obj`` on its surface: ``<front|back>_<left|right>_corner``,
    ``against_<side>``, ``front``, ``back``, ``left``, ``right``, ``middle``."""
    rect = surface_rect(graph, obj)
    if rect is None:
        return set()
    cx, cy, hx, hy = rect
    x, y = obj["position"][0], obj["position"][1]
    u, v = (x - cx) / hx, (y - cy) / hy
    out = set()
    if abs(u) > CORNER and abs(v) > CORNER:
        out.add(f"{'back' if v > 0 else 'front'}_{'right' if u > 0 else 'left'}_corner")
    w = world_half_extents(obj)
    if w is not None:
        gaps = {"back": (cy + hy) - (y + w[1]), "front": (y - w[1]) - (cy - hy),
                "left": (x - w[0]) - (cx - hx), "right": (cx + hx) - (x + w[0])}
        out |= {f"against_{side}" for side, gap in gaps.items() if gap < AGAINST_GAP}
    if v > SIDE:
        out.add("back")
    if v < -SIDE:
        out.add("front")
    if u < -SIDE:
        out.add("left")
    if u > SIDE:
        out.add("right")
    if abs(u) < MIDDLE_U and abs(v) < MIDDLE_V:
        out.add("middle")
    return out


def region_phrases(key: str, is_box: bool) -> list[str]:
    words = BOX_REGION_WORDS if is_box else FURNITURE_REGION_WORDS
    if key.endswith("_corner"):
        fb, lr, _ = key.split("_")
        return [t.format(fb=f, lr=lr) for t in words["corner"] for f in words["fb_words"][fb]]
    return list(words[key])


def article(phrase: str) -> str:
    return ("an " if phrase[:1] in "aeiou" else "a ") + phrase


def source_words(src: dict) -> list[str]:
    """Words a phrase about this source may use (for checks on colour words)."""
    words = src["name"].split()
    words += MATERIAL_WORDS.get(src.get("material", ""), [])
    return [w for phrase in words for w in phrase.split()]
