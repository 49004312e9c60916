"""Samples (an instruction with all candidates of its scene) and their batches, from cached
features only."""
from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import torch

from .features import FeatureStore, source_slot
from .memory import release_memory


@dataclass
class Sample:
    dataset: int  # which of the training datasets
    instruction: dict
    scene: dict
    target: int  # index of the target among scene["objects"]
    source: int  # source slot of the target
    # Instructions of the same image that name another object and do not fit this target
    # (J_p's instruction negative, ``negative_instructions``).
    negatives: tuple[str, ...] = ()
    # What ``collate`` derives from the sample alone (its labels, its feature rows), kept after
    # the first batch: the scene-graph labels cost about 7 % of a training step when redone.
    memo: dict = field(default_factory=dict, repr=False, compare=False)


# The per-object kinds: collate reads them from stacked tables only.  Text stays per
# instruction, as its arrays differ in length.
OBJECT_KINDS = ("target", "context", "relation")


class Rows(Mapping):
    """One kind's features by (scene, object) key, read out of its stacked table.  Keeping the
    loaded per-key arrays beside the table held that kind twice: 0.82 GB of a protocol
    worker's 9 to 10 GB on ds3000 + ds1000x6 (benchmarks/feature_memory.py).  A row is a view
    of the table, of its dtype."""

    def __init__(self, index: dict, table: torch.Tensor):
        self.index, self.table = index, table

    def __getitem__(self, key) -> np.ndarray:
        return self.table[self.index[key]].numpy()

    def __iter__(self):
        return iter(self.index)

    def __len__(self) -> int:
        return len(self.index)


class FeatureSet:
    """Features and samples of one dataset folder."""

    def __init__(self, store: FeatureStore, index: int = 0):
        self.store = store
        self.feats = store.load()
        self.scenes = store.ds.scene_index()
        self.index = index
        self._tables: dict[str, tuple] = {}
        for kind in OBJECT_KINDS:  # each kind kept once, stacked (``Rows``)
            self.feats[kind] = Rows(*self.table(kind))
        self._tables.clear()  # its entries held the per-key arrays; table() rereads each Rows
        release_memory()  # the per-key arrays' pages, which freeing alone keeps in the heap

    def table(self, kind: str) -> tuple[dict, torch.Tensor]:
        """The row of each (scene, object) key and ``feats[kind]`` stacked, as stored (float16
        for the cached maps), so that a batch is one gather and not a stack of many small
        arrays (which took half of ``collate``).  Rebuilt when ``feats[kind]`` is replaced."""
        src = self.feats[kind]
        hit = self._tables.get(kind)
        if hit is None or hit[0] is not src:
            if isinstance(src, Rows):
                hit = (src, src.index, src.table)
            else:
                keys = list(src)
                hit = (src, {k: i for i, k in enumerate(keys)},
                       torch.from_numpy(np.stack([np.asarray(src[k]) for k in keys])))
            self._tables[kind] = hit
        return hit[1], hit[2]

    def samples(self, split: str | None) -> list[Sample]:
        records = []
        for r in self.store.ds.instructions():
            scene = self.scenes.get(r["scene_id"])
            if scene is None or (split and r["split"] != split):
                continue
            ids = [o["object_id"] for o in scene["objects"]]
            if r["target_id"] not in ids or r["instruction_id"] not in self.feats["text"]:
                continue
            records.append((r, scene, ids.index(r["target_id"])))
        by_scene: dict[str, list[dict]] = {}
        for r, _, _ in records:
            by_scene.setdefault(r["scene_id"], []).append(r)
        return [Sample(self.index, r, scene, t, source_slot(scene, r["source_id"]),
                       negative_instructions(r, by_scene[r["scene_id"]]))
                for r, scene, t in records]


def scored_split(sets: list[FeatureSet], split: str | None) -> list[Sample]:
    """The samples of ``split`` (None: all) over ``sets``, for scoring, refusing none at all: a
    split a dataset lacks would otherwise score nothing (top-1 nan after minutes of feature
    loading) or write an empty predictions file over a good one of the same run name."""
    found = [s for fs in sets for s in fs.samples(split)]
    if not found:
        where = ", ".join(str(fs.store.ds.root) for fs in sets)
        what = f"its {split} split" if split else "it"
        raise ValueError(f"{where}: no instructions in {what} to score (the splits are train, "
                         "val and test; --split all scores every one)")
    return found


def negative_instructions(r: dict, same_scene: list[dict]) -> tuple[str, ...]:
    """Instructions of r's image (and split) for another target that r's target does not also
    fit: an ambiguous "the cup" whose ``matches`` hold r's target is no negative for it."""
    return tuple(o["instruction_id"] for o in same_scene
                 if o["target_id"] != r["target_id"]
                 and r["target_id"] not in (o.get("matches") or ()))


def _tokens(texts: list[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
    T = max(len(t) for t in texts)
    tokens = np.zeros((len(texts), T, texts[0].shape[1]), dtype=np.float32)  # (B, T, D) zero-padded
    for i, t in enumerate(texts):
        tokens[i, : len(t)] = t
    return torch.from_numpy(tokens), torch.tensor([len(t) for t in texts])


def collate_negatives(samples: list[Sample], sets: list["FeatureSet"],
                      seeds: list[int]) -> dict[str, torch.Tensor]:
    """One negative instruction per sample, drawn from the sample's own seed (so that it does
    not depend on how a batch is split over processes).  A sample without one gets its own
    instruction as a placeholder and ``neg_has`` False."""
    texts, has = [], []
    for s, seed in zip(samples, seeds):
        pick = (random.Random(seed ^ 0x5EED).choice(s.negatives) if s.negatives
                else s.instruction["instruction_id"])
        texts.append(sets[s.dataset].feats["text"][pick])
        has.append(bool(s.negatives))
    tokens, lengths = _tokens(texts)
    return {"neg_tokens": tokens, "neg_lengths": lengths, "neg_has": torch.tensor(has)}


def landmarks(s: Sample, negations: bool = False) -> list[bool]:
    """Per candidate of s's scene: is it one of the landmarks its instruction's frame names
    (category, and colour where the frame gives one), the target aside?  All False for an
    instruction without a frame (people's, PFN-PIC's): J_lm then says nothing about it.
    ``negations``: a negation frame without a relation ("the lego brick that is not black")
    names the objects it excludes (``excluded``) as its landmarks."""
    frame = s.instruction.get("frame") or {}
    if negations and frame.get("not_color") and not frame.get("relation"):
        return excluded(s)
    named = frame.get("landmarks") or []
    return [i != s.target and any(o["category"] == m["category"]
                                  and m.get("color", o["color"]) == o["color"] for m in named)
            for i, o in enumerate(s.scene["objects"])]


def excluded(s: Sample) -> list[bool]:
    """Per candidate: is it of the frame's kind in the colour the frame excludes (the black
    lego bricks of "the lego brick that is not black", wherever they lie)?"""
    frame = s.instruction["frame"]
    return [o["category"] == frame["category"] and o["color"] == frame["not_color"]
            for o in s.scene["objects"]]


def relation_holds(s: Sample, negations: bool = False) -> list[bool] | None:
    """Per candidate of s's scene: does it stand in the relation its instruction's frame names
    to one of the frame's landmarks, by the scene graph's own predicate (what the generator
    meant by "left of")?  Every candidate holds for a frame without a relation, so J_rel
    teaches the landmark relation to rank nothing there; None without a frame (people's,
    PFN-PIC's): J_rel says nothing about it.  ``negations``: a negation frame without a
    relation is the relation "is not one of the excluded objects" (``excluded``)."""
    from scenegen.language.frames import Ref, resolve_ref
    from scenegen.language.graph import SceneGraph
    frame = s.instruction.get("frame")
    if not frame:
        return None
    ids = [o["object_id"] for o in s.scene["objects"]]
    rel = frame.get("relation")
    if negations and frame.get("not_color") and not rel:
        return [not x for x in excluded(s)]
    if not rel:
        return [True] * len(ids)
    graph = SceneGraph(s.scene)
    marks = [resolve_ref(Ref(**m), graph) for m in frame.get("landmarks", ())]
    if rel == "between":
        return [any(graph.between(i, b, c) for b in marks[0] for c in marks[1]) for i in ids]
    return [any(graph.relation(rel, i, m) for m in marks[0]) for i in ids]


def _place_group(s: Sample, graph, frame, positioned: bool) -> set[str]:
    """The objects ``frame`` fits, in the target's place (source and surface) where the
    instruction has a position: the resolver applies a position within each place."""
    from scenegen.language.frames import resolve
    fits = resolve(frame, graph)
    if not positioned:
        return fits
    target = s.scene["objects"][s.target]["object_id"]
    return {i for i in fits if i == target or graph.same_place(i, target)}


def like_objects(s: Sample) -> list[bool] | None:
    """Per candidate of s's scene: does its frame fit it once the position and size are
    dropped ("the tubes in the bottom right box", among which "rightmost" picks one)?  The
    kin comparison's membership label (``kin.KinComparison``); None without a frame."""
    from scenegen.language.frames import Frame
    from scenegen.language.graph import SceneGraph
    if not s.instruction.get("frame"):
        return None
    frame = Frame.from_dict(s.instruction["frame"])
    # A size compares with its kind wherever it lies; a position within the target's place.
    like = _place_group(s, SceneGraph(s.scene), frame.with_(position=None, size=None),
                        bool(frame.position))
    return [o["object_id"] in like for o in s.scene["objects"]]


def comparison_holds(s: Sample) -> list[bool] | None:
    """Per candidate: does it hold the frame's position among the others the frame fits
    without its position (the scene graph's ``position_holders``, with the candidate among
    them wherever it lies, so that the label follows the geometry the comparison sees) and
    have the frame's size class?  Every candidate holds for a frame with neither; None
    without a frame."""
    from scenegen.language.frames import Frame
    from scenegen.language.graph import SceneGraph
    if not s.instruction.get("frame"):
        return None
    frame = Frame.from_dict(s.instruction["frame"])
    objects = s.scene["objects"]
    holds = [frame.size in (None, o["size"]) for o in objects]
    if frame.position:
        graph = SceneGraph(s.scene)
        group = _place_group(s, graph, frame.with_(position=None), True)
        holds = [h and o["object_id"] in graph.position_holders(
                     frame.position, [*sorted(group - {o["object_id"]}), o["object_id"]])
                 for h, o in zip(holds, objects)]
    return holds


def _labels(s: Sample, negations: bool, kin: bool) -> dict[str, list[bool]]:
    """The per-candidate labels of ``collate``, computed once per sample and setting."""
    key = ("labels", negations, kin)
    if key not in s.memo:
        n = len(s.scene["objects"])
        h = relation_holds(s, negations)
        out = {"landmark": landmarks(s, negations), "holds": h or [False] * n,
               "holds_known": [h is not None] * n}
        if kin:
            c = comparison_holds(s)
            out.update(like=like_objects(s) or [False] * n, compare=c or [False] * n,
                       compare_known=[c is not None] * n,
                       compare_position=[bool((s.instruction.get("frame") or {})
                                              .get("position"))] * n)
        s.memo[key] = out
    return s.memo[key]


def _rows(s: Sample, fs: FeatureSet, kind: str) -> torch.Tensor:
    """Rows of s's candidates in ``fs``'s ``kind`` table, in scene order, (n,)."""
    index, _ = fs.table(kind)
    hit = s.memo.get(("rows", kind))
    if hit is None or hit[0] is not index:  # a table rebuilt (feats replaced) has new rows
        hit = (index, torch.tensor([index[(s.scene["scene_id"], o["object_id"])]
                                    for o in s.scene["objects"]]))
        s.memo[("rows", kind)] = hit
    return hit[1]


def _gather(samples: list[Sample], sets: list[FeatureSet], kind: str) -> torch.Tensor:
    """Every candidate's ``kind`` features as float32, (M, ...): one gather per dataset."""
    rows = torch.cat([_rows(s, sets[s.dataset], kind) for s in samples])  # (M,)
    used = sorted({s.dataset for s in samples})
    if len(used) == 1:
        return sets[used[0]].table(kind)[1].index_select(0, rows).float()
    which = torch.cat([torch.full((len(s.scene["objects"]),), s.dataset) for s in samples])
    first = sets[used[0]].table(kind)[1]
    out = torch.empty((len(rows), *first.shape[1:]), dtype=torch.float32)
    for d in used:
        at = which == d
        out[at] = sets[d].table(kind)[1].index_select(0, rows[at]).float()
    return out


LABELS = ("landmark", "holds", "holds_known")
KIN_LABELS = ("like", "compare", "compare_known", "compare_position")


def collate(samples: list[Sample], sets: list[FeatureSet],
            negations: bool = False, kin: bool = False) -> dict[str, torch.Tensor]:
    """``negations``: negation frames teach the landmark relation (``relation_holds``).
    ``kin``: the kin comparison's labels too (``like_objects``, ``comparison_holds``), which
    only training reads.  Candidates of a sample are contiguous and in scene order."""
    texts = [sets[s.dataset].feats["text"][s.instruction["instruction_id"]] for s in samples]
    tokens, lengths = _tokens(texts)
    names = LABELS + (KIN_LABELS if kin else ())
    labels = {k: [] for k in names}
    owner, slots = [], []
    for b, s in enumerate(samples):
        for k, v in _labels(s, negations, kin).items():
            labels[k] += v
        owner += [b] * len(s.scene["objects"])
        if "slots" not in s.memo:
            s.memo["slots"] = [source_slot(s.scene, o["source_id"]) for o in s.scene["objects"]]
        slots += s.memo["slots"]
    # "like": of the described kind; "compare": holds the position and size; "compare_known":
    # its sample has a frame; "compare_position": the frame has a position (each (M,)).
    return {**{k: torch.tensor(v, dtype=torch.bool) for k, v in labels.items()},
            "tokens": tokens,
            "lengths": lengths,
            "f_t": _gather(samples, sets, "target"),  # (M, Dt)
            "f_c": _gather(samples, sets, "context"),  # (M, C, h, w)
            "x_r": _gather(samples, sets, "relation"),  # (M, R)
            "owner": torch.tensor(owner),  # (M,)
            "target": torch.tensor([s.target for s in samples]),  # (B,) index within the sample
            "source": torch.tensor([s.source for s in samples]),  # (B,)
            "slots": torch.tensor(slots),  # (M,) source slot of every candidate
            }


def subset(batch: dict[str, torch.Tensor], keep: torch.Tensor) -> dict[str, torch.Tensor]:
    """The batch restricted to the candidates ``keep`` (sorted indices); the per-sample entries
    (tokens, lengths, target, source) are unchanged, so ``target`` must not be used on it."""
    out = dict(batch)
    for k in ("f_t", "f_c", "x_r", "owner", "slots", "landmark", "holds", "holds_known",
              "like", "compare", "compare_known", "compare_position"):
        if k in batch:
            out[k] = batch[k][keep]  # (M', ...)
    return out
