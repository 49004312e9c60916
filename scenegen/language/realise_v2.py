"""Phrasing v2: a frame said the way people wrote free-form instructions for these scenes.

People's instructions are about twice as long as v1's (median 24 words against 12) and are
built differently: the place first ("Top left bin: there's a ... . Hand me that one."), the
destination as its own sentence ("... Then leave it on the bed."), shape and appearance words,
their own colour words, where in the box the object lies, a distractor ruled out, hedges and
polite requests.  The frame is said in full (every attribute the resolver checks); the phrases
(``phrases.py``) add only what is true of every candidate the frame fits.  Optional sentences
are added only while the text stays within people's lengths, so the text encoder, which reads
40 tokens, sees the whole instruction most of the time.
"""
from __future__ import annotations

import re

import numpy as np

from . import lexicon as lx
from .frames import Frame
from .graph import SceneGraph
from .phrases import (EXTREME_POST, Ctx, dest_phrase, distractor, head, noun_phrase, place,
                      place_text, plain_place, relation_text)
from .realise import NOUNS, _typo

ASK = ["could you grab {np}", "can you bring me {np}", "would you mind fetching {np}",
       "please hand me {np}", "I need {np}", "can I have {np}", "pass me {np}",
       "would you pick up {np} for me", "go get {np}", "fetch {np}", "bring me {np}",
       "I'd like {np}", "grab {np} for me", "could you get me {np}", "hand me {np}"]
ASK_IT = ["hand me that one", "could you bring it to me", "that one, please", "can you grab it",
          "bring that over", "pass it here, please", "that's the one I want",
          "could you pick it up for me", "could you fetch it for me", "can I have it"]
# With a destination the object goes elsewhere, so the request is to take it, not to hand it over.
TAKE = ["could you grab {np}", "can you pick up {np}", "please take {np}", "grab {np}",
        "would you pick up {np}", "take {np}", "pick up {np}"]
TAKE_IT = ["could you grab it", "can you pick it up", "take that one", "pick that one up",
           "grab that one"]
THERE_IS = ["there's {np}", "there is {np}", "you'll see {np}", "there should be {np}"]
LOOKING = ["I'm looking for {np}", "I'm after {np}", "I want {np}", "I need {np}"]
MOVE = ["take {np} and {put} it {dest}", "move {np} over to {dest_np}",
        "could you take {np} and {put} it {dest}", "grab {np} and {put} it {dest}"]
DEST_SENTENCE = ["then {put} it {dest}", "{put} it {dest} when you're done",
                 "once you have it, {put} it {dest}", "please {put} it {dest}"]
PUT = ["put", "leave", "pop", "set", "drop"]
POLITE_INLINE = ["please", "please", "if you don't mind", "when you get a chance"]
POLITE_SENTENCE = ["thanks", "thank you", "thanks a lot"]
HEDGES = ["I think it's {a}", "it might be {a}", "probably {a}", "I'm pretty sure it's {a}"]
CASUAL = ["hey, ", "ok so ", "um, ", "right, ", "hi robot, ", "so "]
QUESTION = re.compile(r"(^|, )(could|can|would) (you|I)\b", re.IGNORECASE)
STRUCTURES = ["short", "request", "place_first", "describe"]
STRUCTURE_WEIGHTS = [0.15, 0.3, 0.3, 0.25]
MAX_WORDS = 32  # optional sentences stop here: people's 90th percentile is 32 words


def _words(sentences: list[str]) -> int:
    return sum(len(s.split()) for s in sentences)


def _core(ctx: Ctx, structure: str, parts: dict) -> tuple[list[str], str, bool]:
    """The sentences that say the frame: (sentences, form, whether the first ends with the NP)."""
    pre, noun, post, rel, p, locs = (parts[k] for k in ("pre", "noun", "post", "rel", "place", "locs"))
    ask, ask_it = parts["ask"], parts["ask_it"]
    # "there's a leftmost mug" / "there's a mug furthest to the left" are not said
    extreme_first = ctx.frame.position in EXTREME_POST
    if structure in ("short", "request"):
        np_ = noun_phrase(pre, noun, post + parts["inline_locs"])
        if parts["dest"] and ctx.chance(0.5):
            template = ctx.pick(MOVE)
            parts["dest_said"] = True
            return [template.format(np=np_, put=parts["put"], dest=parts["dest"],
                                    dest_np=parts["dest_np"])], structure + "/move", False
        template = ctx.pick(ask)
        return [template.format(np=np_)], structure, template.endswith("{np}")
    if structure == "place_first":
        rest = post + ([rel] if rel else [])
        u = ctx.rng.uniform()
        if u < 0.45 and not extreme_first:
            there = ctx.pick(THERE_IS).format(np=noun_phrase(pre, noun, rest, "a"))
            return [f"{place_text(p)} {there}", ctx.pick(ask_it)], "place_first/there_is", False
        if u < 0.7 and ctx.sources[ctx.frame.source]["kind"] == "box":
            label = p["np"].removeprefix("the ")
            what = noun_phrase(pre, noun, rest) + (f", {p['region']}" if p["region"] else "")
            return [f"{label}: {what}", ctx.pick(ask_it)], "place_first/label", False
        template = ctx.pick(ask)
        return ([f"{place_text(p)}, {template.format(np=noun_phrase(pre, noun, rest))}"],
                "place_first/ask", template.endswith("{np}"))
    if locs and ctx.chance(0.5):
        return ([ctx.pick(LOOKING).format(np=noun_phrase(pre, noun, post)),
                 "it's " + ", ".join(parts["its_locs"]), ctx.pick(ask_it)], "describe/its", False)
    locs = parts["inline_locs"]
    if extreme_first:
        first = ctx.pick(LOOKING).format(np=noun_phrase(pre, noun, post + locs))
    else:
        first = ctx.pick(THERE_IS).format(np=noun_phrase(pre, noun, post + locs, "a"))
    return [first, ctx.pick(ask_it)], "describe/there_is", False


def _finish(sentences: list[str], ctx: Ctx) -> str:
    out = []
    for s in sentences:
        s = s.strip()
        out.append(s[0].upper() + s[1:] + ("?" if QUESTION.search(s) else "."))
    text = " ".join(out)
    if ctx.chance(0.15):
        text = text.rstrip(".")
    if ctx.chance(0.2):
        text = text.lower()  # typed in a hurry: "i need the black pen off the table"
    return text


def realise_v2(frame: Frame, scene: dict, graph: SceneGraph, fits: set[str], target: str,
               rng: np.random.Generator, typo_rate: float = 0.05,
               casual_rate: float = 0.1) -> tuple[str, set[str], str, dict]:
    """(text, tags, template, mentions) for a frame in a scene; ``fits`` is what the resolver
    finds for the frame."""
    ctx = Ctx(frame, scene, graph, fits, target, rng)
    structure = STRUCTURES[int(rng.choice(len(STRUCTURES), p=STRUCTURE_WEIGHTS))]
    if structure == "place_first" and frame.source is None:
        structure = "describe"
    short = structure == "short"
    pre, noun, post = head(ctx, 0.1 if short else 0.3)
    rel = relation_text(ctx)
    p = plain_place(ctx) if short else place(ctx)
    put = ctx.pick(PUT)
    dest, dest_np = dest_phrase(ctx, frame.destination, put) if frame.destination else (None, None)
    if dest:
        ctx.tags.add("destination")
    # (inline, sentence-final) forms of the relation and the place, in the order they are said
    pairs = [(x, y) for x, y in ((rel, rel), (p and place_text(p), p and place_text(p, "after")))
             if x]
    if len(pairs) == 2 and ctx.chance(0.3):
        pairs.reverse()
    locs = [x for x, _ in pairs]
    inline_locs = [f"{locs[0]},", locs[1]] if len(locs) == 2 and ctx.chance(0.5) else locs
    parts = {"pre": pre, "noun": noun, "post": post, "rel": rel, "place": p, "locs": locs,
             "inline_locs": inline_locs, "its_locs": [y for _, y in pairs],
             "ask": TAKE if dest else ASK, "ask_it": TAKE_IT if dest else ASK_IT,
             "put": put, "dest": dest, "dest_np": dest_np, "dest_said": False}
    sentences, form, np_last = _core(ctx, structure, parts)
    core = len(sentences)
    if structure == "place_first":
        ctx.tags.add("place_first")
    if dest and not parts["dest_said"]:
        if sentences[-1] in TAKE_IT and ctx.chance(0.35):
            sentences[-1] += f" and {put} it {dest}"
        else:
            sentences.append(ctx.pick(DEST_SENTENCE).format(put=put, dest=dest))
    if not short:
        _optional(ctx, sentences, core, np_last)
    if len(sentences) > 1:
        ctx.tags.add("verbose")
    text = _finish(sentences, ctx)
    if rng.uniform() < casual_rate:
        text = ctx.pick(CASUAL) + text[0].lower() + text[1:]
        ctx.tags.add("casual")
    if rng.uniform() < typo_rate:
        text = _typo(text, rng)
        ctx.tags.add("typo")
    return text, ctx.tags, f"v2:{form}", ctx.mentions


def _optional(ctx: Ctx, sentences: list[str], core: int, np_last: bool) -> None:
    """A hedge, a distractor and a polite word, each only while the text stays short enough.
    The hedge and the distractor follow the description (the first ``core`` sentences say the
    frame), so a destination sentence stays at the end."""
    kinds = ["core"] * len(sentences)  # a polite word goes only on a request
    if "shape" in ctx.tags and ctx.chance(0.5):
        hedge = ctx.pick(HEDGES).format(a=lx.article(NOUNS[ctx.frame.category][0]))
        if _words(sentences) + len(hedge.split()) <= MAX_WORDS:
            if len(sentences) == 1 and ctx.chance(0.5):
                sentences[0] += f", {hedge[0].lower() + hedge[1:]}"
                kinds[0] = "hedge"
            else:
                sentences.insert(1, hedge)
                kinds.insert(1, "hedge")
                core += 1
            ctx.tags.add("hedge")
    found = distractor(ctx) if ctx.chance(0.4) else None
    if found is not None:
        inline, sentence, mention = found
        if np_last and kinds[0] == "core" and ctx.chance(0.5) \
                and _words(sentences) + len(inline.split()) <= MAX_WORDS:
            sentences[0] += f", {inline}"
        elif _words(sentences) + len(sentence.split()) <= MAX_WORDS:
            where = 1 if core > 1 and "hedge" not in kinds and ctx.chance(0.5) else core
            sentences.insert(where, sentence)
            kinds.insert(where, "distractor")
        else:
            found = None
        if found is not None:
            ctx.mentions["distractor"] = mention
            ctx.tags.add("distractor")
    if ctx.chance(0.3) and _words(sentences) < MAX_WORDS - 2:
        last = sentences[-1]
        if ctx.chance(0.6) and kinds[-1] == "core" and "please" not in last \
                and not last.startswith("that"):
            sentences[-1] += f", {ctx.pick(POLITE_INLINE)}"
        else:
            sentences.append(ctx.pick(POLITE_SENTENCE))
