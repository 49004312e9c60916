"""Surface realisation: a frame becomes an English instruction, and says which phenomena it used.

Tags: color, size, category_synonym, landmark, source, position, negation, destination,
ambiguous (added by the caller from the resolver), typo and casual (surface noise).
"""
from __future__ import annotations

import numpy as np

from .frames import Frame, Ref

class _Nouns(dict):
    """World v1's nouns as written below; a category only a later world's catalogue holds
    takes that catalogue's synonyms (scenegen/assets/categories.toml), its usual name first."""

    def __missing__(self, category: str) -> list[str]:
        from ..assets.catalogue import category_table
        row = category_table().get(category)
        if row is None:
            raise KeyError(category)
        self[category] = list(row["synonyms"])
        return self[category]


NOUNS = _Nouns({  # the first name is the canonical one; others are synonyms (tag category_synonym)
    "mug": ["mug", "coffee mug"], "duck": ["duck", "rubber duck", "toy duck"],
    "teddy_bear": ["teddy bear", "teddy", "stuffed bear", "plush bear"],
    "lego_brick": ["lego brick", "lego", "toy brick"], "jenga_block": ["jenga block", "jenga piece"],
    "domino": ["domino", "domino tile"], "block": ["block", "cube", "toy cube"],
    "bottle": ["bottle", "plastic bottle"], "can": ["can", "tin", "soda can"],
    "carton": ["carton", "juice carton", "drink carton"], "cup": ["cup", "paper cup"],
    "tube": ["tube", "toothpaste tube", "tube of cream"], "sponge": ["sponge", "kitchen sponge"],
    "book": ["book", "notebook"], "ball": ["ball", "toy ball"],
    "glue_stick": ["glue stick", "glue"], "marker": ["marker", "marker pen", "felt pen"],
    "tissue_box": ["tissue box", "box of tissues"], "remote": ["remote", "remote control", "tv remote"],
})
SIZE_WORDS = {"small": ["small", "little"], "medium": ["medium-sized", "mid-sized"],
              "large": ["large", "big"]}
BOX_WORDS = {"tl": ["top left", "upper left"], "tr": ["top right", "upper right"],
             "bl": ["bottom left", "lower left"], "br": ["bottom right", "lower right"]}
RELATION_WORDS = {"left_of": ["to the left of", "left of"], "right_of": ["to the right of", "right of"],
                  "in_front_of": ["in front of"], "behind": ["behind"],
                  "next_to": ["next to", "beside"], "near": ["near", "close to"]}
VERBS = ["bring me {np}", "grab {np}", "pick up {np}", "get me {np}", "fetch {np}",
         "hand me {np}", "could you bring me {np}", "please pick up {np}", "i need {np}",
         "can you get {np} for me", "give me {np}", "bring {np} to me", "go and grab {np}",
         "could you please hand me {np}", "i would like you to bring me {np}",
         "please go and fetch {np} for me"]
ROOM_VERBS = ["go to the {room} and get {np}", "go to the {room} and bring me {np}"]
ROOMS = ["kitchen", "living room", "bedroom", "dining room", "study"]
MOVE_VERBS = ["take {np} and put it {prep} {dest}", "move {np} to {dest}",
              "pick up {np} and place it {prep} {dest}", "put {np} {into} {dest}",
              "grab {np} and drop it {prep} {dest}", "take {np} and move it to {dest}"]
CASUAL = ["hey robot, ", "ok so ", "um, ", "robot, ", "hi! "]


def _pick(rng: np.random.Generator, options):
    return options[int(rng.integers(len(options)))]


def _place_np(sources: dict, source: str, surface: str | None, rng) -> str:
    """The source as a noun phrase: "the top left box", "the upper row of the wooden shelf"."""
    src = sources[source]
    if src["kind"] == "box":
        return f"the {_pick(rng, BOX_WORDS.get(source, [src['name'].removesuffix(' box')]))} box"
    if surface is not None:
        surf = next(s for s in src["surfaces"] if s["surface_id"] == surface)
        return f"the {surf['name']} of the {src['name']}"
    return f"the {src['name']}"


def _source_phrase(sources: dict, source: str, surface: str | None, rng) -> str:
    src = sources[source]
    if src["kind"] == "box":
        if rng.uniform() < 0.15:
            return f"in the box at the {_pick(rng, BOX_WORDS.get(source, ['side']))}"
        return "in " + _place_np(sources, source, surface, rng)
    if surface is not None and surface == "top":
        return f"on top of the {src['name']}"
    return "on " + _place_np(sources, source, surface, rng)


def _ref_phrase(ref: Ref, rng) -> str:
    words = ["the"]
    if ref.size:
        words.append(_pick(rng, SIZE_WORDS[ref.size]))
    if ref.color:
        words.append(ref.color)
    words.append(NOUNS[ref.category][0])
    return " ".join(words)


def noun_phrase(frame: Frame, sources: dict, rng, tags: set[str]) -> str:
    nouns = NOUNS[frame.category]
    noun = nouns[0]
    if len(nouns) > 1 and rng.uniform() < 0.35:
        noun = _pick(rng, nouns[1:])
        tags.add("category_synonym")
    pre = []
    if frame.position in ("leftmost", "rightmost", "frontmost", "backmost"):
        pre.append(frame.position)
        tags.add("position")
    if frame.size:
        pre.append(_pick(rng, SIZE_WORDS[frame.size]))
        tags.add("size")
    if frame.color:
        pre.append(frame.color)
        tags.add("color")
    phrase = " ".join(["the", *pre, noun])
    if frame.not_color:
        phrase += _pick(rng, [f" that is not {frame.not_color}", f" which isn't {frame.not_color}",
                              f" that isn't {frame.not_color}"])
        tags.add("negation")
    if frame.relation == "between":
        a, b = frame.landmarks
        phrase += f" between {_ref_phrase(a, rng)} and {_ref_phrase(b, rng)}"
        tags.add("landmark")
    elif frame.relation:
        phrase += f" {_pick(rng, RELATION_WORDS[frame.relation])} {_ref_phrase(frame.landmarks[0], rng)}"
        tags.add("landmark")
    if frame.position in ("middle", "corner"):
        where = "in the middle of" if frame.position == "middle" else "in the corner of"
        phrase += f" {where} {_place_np(sources, frame.source, frame.surface, rng)}"
        tags.update({"position", "source"})
    elif frame.source:
        phrase += " " + _source_phrase(sources, frame.source, frame.surface, rng)
        tags.add("source")
    return phrase


def _destination_phrase(sources: dict, dest: str, rng) -> str:
    return _place_np(sources, dest, None, rng)


def realise(frame: Frame, scene: dict, rng: np.random.Generator, typo_rate: float = 0.05,
            casual_rate: float = 0.1) -> tuple[str, set[str], str]:
    """(text, tags, template) for a frame in a scene."""
    sources = {s["source_id"]: s for s in scene["sources"]}
    tags: set[str] = set()
    np_ = noun_phrase(frame, sources, rng, tags)
    if frame.destination:
        template = _pick(rng, MOVE_VERBS)
        box = sources[frame.destination]["kind"] == "box"
        text = template.format(np=np_, dest=_destination_phrase(sources, frame.destination, rng),
                               prep="in" if box else "on", into="into" if box else "onto")
        tags.add("destination")
    elif scene["layout"] == "room" and rng.uniform() < 0.2:
        template = _pick(rng, ROOM_VERBS)
        text = template.format(np=np_, room=_pick(rng, ROOMS))
    else:
        template = _pick(rng, VERBS)
        text = template.format(np=np_)
    if rng.uniform() < casual_rate:
        text = _pick(rng, CASUAL) + text
        tags.add("casual")
    if rng.uniform() < typo_rate:
        text = _typo(text, rng)
        tags.add("typo")
    text = text[0].upper() + text[1:] if rng.uniform() < 0.6 else text
    if rng.uniform() < 0.5:
        text += "."
    return text, tags, template


def _typo(text: str, rng) -> str:
    """One slip of the keyboard in a word of four or more letters: swap, drop or double."""
    words = text.split(" ")
    long_words = [i for i, w in enumerate(words) if len(w) >= 4 and w.isalpha()]
    if not long_words:
        return text
    i = long_words[int(rng.integers(len(long_words)))]
    w = words[i]
    j = int(rng.integers(1, len(w) - 1))
    kind = int(rng.integers(3))
    if kind == 0:
        w = w[:j] + w[j + 1] + w[j] + w[j + 2:]
    elif kind == 1:
        w = w[:j] + w[j + 1:]
    else:
        w = w[:j] + w[j] + w[j:]
    words[i] = w
    return " ".join(words)
