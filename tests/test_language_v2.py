"""Phrasing v2 of templated instructions: v1 unchanged to the byte, v2 deterministic, and every
statement v2 adds (a region inside the box or on the surface, a shape word, a distractor, a
colour word) recomputed from the scene record and found true of every candidate its frame fits."""
from __future__ import annotations

import hashlib
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import run_subprocess
from lang_helpers import box_scene

from scenegen import cli as scenegen_cli
from scenegen.catalogue import PALETTE
from scenegen.dataset import Dataset, dumps_line, validate_dataset
from scenegen.language import Frame, InstructConfig, SceneGraph, instructions_for_scene, resolve
from scenegen.language import instruct, lexicon as lx
from scenegen.language.frames import resolve_ref
from scenegen.language.realise import BOX_WORDS, NOUNS, SIZE_WORDS
from scenegen.language.stats import tokens

FIXTURE = Path(__file__).parent / "fixtures" / "lang_v1"
# sha256 of instructions.jsonl as `scenegen instruct COPY [ARGS] --quiet` wrote it with the code
# of commit 8b37da2, before phrasing v2 existed, on a copy of tests/fixtures/lang_v1.  That folder
# holds the dataset.json and scenes.jsonl of
#   scenegen --scenes 8 --layout mixed --seed 11 --width 240 --height 180 --box-objects 6-14 \
#            --workers 1 --out DIR
# (8 scenes, 37 candidates, both layouts), kept so the check needs no physics run.
V1_SHA = {
    (): "1ac850b240d6a096096b46b8211f236ca80e98a255e9fe83969e17c788f53e93",
    ("--per-target", "4", "--seed", "5", "--typo-rate", "0.3", "--casual-rate", "0.3",
     "--destination-rate", "0.6", "--ambiguous-rate", "0.2"):
        "1556ca12a988975abc5be7d5c10aaec87a9d8758eab95296490b587abd44ff34",
}
# The same for synthetic_v1_records() below, run at commit 8b37da2.
V1_SYNTHETIC_SHA = "11e142c2063cd3581a422d1c5d3c9d83eb4c39218555b07304c414c5a9aa4295"
SIZE_TOKENS = {w: size for size, words in SIZE_WORDS.items() for w in words}
CREATED = "2026-01-01T00:00:00Z"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _copy_fixture(tmp_path: Path) -> Path:
    out = tmp_path / "ds"
    shutil.copytree(FIXTURE, out)
    return out


# --------------------------------------------------------------------------- v1 unchanged
@pytest.mark.parametrize("args", list(V1_SHA))
def test_v1_output_is_byte_identical_to_before_v2(cli, tmp_path, args):
    ds = _copy_fixture(tmp_path)
    assert cli("instruct", ds, *args, "--quiet").code == 0  # the default is v2 now
    assert _sha(ds / "instructions.jsonl") != V1_SHA[args]
    assert Dataset(ds).manifest["instructions"]["phrasing"] == "v2"
    assert cli("instruct", ds, *args, "--phrasing", "v1", "--quiet").code == 0
    assert _sha(ds / "instructions.jsonl") == V1_SHA[args]
    m = Dataset(ds).manifest["instructions"]
    assert m["generator"] == "template-v1" and m["phrasing"] == "v1"
    assert all("mentions" not in r and r["annotator"] == "template-v1"
               for r in Dataset(ds).instructions())


def synthetic_v1_records() -> list[dict]:
    rng = np.random.default_rng(2024)
    cats = ["mug", "duck", "ball", "book", "can", "sponge", "marker"]
    cols = ["red", "blue", "green", "yellow"]
    out = []
    for s in range(40):
        objs = [(f"o{i}", cats[int(rng.integers(len(cats)))], cols[int(rng.integers(len(cols)))],
                 ["small", "medium", "large"][int(rng.integers(3))],
                 ["tl", "tr", "bl", "br"][int(rng.integers(4))],
                 round(float(rng.uniform(-0.16, 0.16)), 4), round(float(rng.uniform(-0.12, 0.12)), 4))
                for i in range(int(rng.integers(1, 15)))]
        scene = box_scene(objs, scene_id=f"s{s:06d}", index=s)
        out += instructions_for_scene(scene, InstructConfig(seed=s % 5, phrasing="v1"), 3, CREATED)
    return out


def test_v1_on_synthetic_scenes_is_byte_identical_to_before_v2():
    digest = hashlib.sha256("".join(dumps_line(r) for r in synthetic_v1_records()).encode())
    assert digest.hexdigest() == V1_SYNTHETIC_SHA


# --------------------------------------------------------------------------- the v2 checks
def _extent_adjectives(obj: dict) -> set[str]:
    """long / thin / flat / tiny / tall restated from the documented thresholds."""
    a, b, c = sorted(obj.get("extent", [0.05] * 3), reverse=True)
    out = set()
    if a / b >= 2.2 and a >= 0.07:
        out.add("long")
        if b / a <= 0.25:
            out.add("thin")
    if c / b <= 0.45:
        out.add("flat")
    if a < 0.045:
        out.add("tiny")
    w = lx.world_half_extents(obj)
    if "orientation" in obj and w[2] >= 1.5 * max(w[0], w[1]) and a / b >= 1.4:
        out.add("tall")
    return out


def _region_holds(key: str, obj: dict, scene: dict) -> bool:
    """The in-surface region, recomputed from the object's position and its surface record."""
    src = next(s for s in scene["sources"] if s["source_id"] == obj["source_id"])
    surf = next(s for s in src["surfaces"] if s["surface_id"] == obj.get("surface_id", "inside"))
    (cx, cy), (hx, hy) = surf["center"], surf["half"]
    x, y = obj["position"][:2]
    u, v = (x - cx) / hx, (y - cy) / hy
    if key.endswith("_corner"):
        fb, lr, _ = key.split("_")
        return (v < -0.55 if fb == "front" else v > 0.55) and (u < -0.55 if lr == "left" else u > 0.55)
    if key.startswith("against_"):
        w = lx.world_half_extents(obj)
        gap = {"back": (cy + hy) - (y + w[1]), "front": (y - w[1]) - (cy - hy),
               "left": (x - w[0]) - (cx - hx), "right": (cx + hx) - (x + w[0])}[key[8:]]
        return gap < 0.012
    return {"front": v < -0.45, "back": v > 0.45, "left": u < -0.45, "right": u > 0.45,
            "middle": abs(u) < 0.3 and abs(v) < 0.35}[key]


def check_v2(rec: dict, scene: dict) -> None:
    graph = SceneGraph(scene)
    objs = {o["object_id"]: o for o in scene["objects"]}
    frame = Frame.from_dict(rec["frame"])
    fits = resolve(frame, graph)
    target = objs[rec["target_id"]]
    tags, mentions = set(rec["tags"]), rec["mentions"]
    text = rec["text"].lower()
    clean = "typo" not in tags
    assert rec["annotator"] == "template-v2" and rec["template"].startswith("v2:")
    assert rec["matches"] == sorted(fits) and rec["target_id"] in fits
    assert rec["unique"] == (fits == {rec["target_id"]}) and ("ambiguous" in tags) != rec["unique"]
    assert frame.color in (None, *target.get("colors", [target["color"]]))  # two-tone: either
    assert frame.size in (None, target["size"])
    assert frame.source in (None, target["source_id"])
    assert frame.not_color not in target.get("colors", [target["color"]])
    for ref in frame.landmarks:
        assert len(resolve_ref(ref, graph)) == 1
    for tag, said in (("color", frame.color), ("negation", frame.not_color),
                      ("landmark", frame.relation), ("source", frame.source),
                      ("position", frame.position), ("destination", frame.destination)):
        assert (tag in tags) == (said is not None), (tag, rec)
    matches = [objs[i] for i in rec["matches"]]
    # In-surface position: true of every candidate, and said.
    assert ("region" in mentions) == ("in_surface_position" in tags)
    if "region" in mentions:
        key = mentions["region"]
        assert all(_region_holds(key, m, scene) for m in matches), (key, rec["text"])
        is_box = graph.sources[target["source_id"]]["kind"] == "box"
        assert not clean or any(p.lower() in text for p in lx.region_phrases(key, is_box)), rec
    # Shape words: from the target's category and extent lexicon, true of every candidate.
    if "shape" in mentions:
        shape = mentions["shape"]
        for m in matches:
            assert set(shape["adjectives"]) <= _extent_adjectives(m), (shape, m)
        noun = shape["noun"]
        if shape["replaces_category"]:
            assert "shape" in tags
            nouns = {n: needs for n, needs in lx.SHAPE_NOUNS[target["category"]]}
            assert noun in nouns or (noun == lx.GENERIC_NOUN and shape["adjectives"])
            assert nouns.get(noun, frozenset()) <= _extent_adjectives(target)
            assert not clean or noun in text
            accept = lambda n: lx.fits_shape(objs[n.object_id], noun, shape["adjectives"])  # noqa: E731
            assert resolve(frame, graph, accept) == fits  # as identifying as the frame says
        assert not clean or all(a in text for a in shape["adjectives"])
    else:
        assert "shape" not in tags
    # Distractor: an object of the scene, not the target, not a candidate; the contrast holds.
    assert ("distractor" in mentions) == ("distractor" in tags)
    if "distractor" in mentions:
        d_id, via = mentions["distractor"]["object_id"], mentions["distractor"]["via"]
        assert d_id in objs and d_id != rec["target_id"] and d_id not in fits
        d = graph.nodes[d_id]
        if via == "source":
            assert (d.source_id, d.surface_id) not in {
                (graph.nodes[i].source_id, graph.nodes[i].surface_id) for i in fits}
        else:
            assert all(graph.relation(via, d_id, i) for i in fits), (via, rec["text"])
    if "color_word" in mentions:
        word = mentions["color_word"]
        assert word in lx.COLOR_VARIANTS[frame.color] or \
            word == f"{frame.color}-and-{lx.ACCENT.get(frame.category)}"
        assert "color_variant" in tags and (not clean or word in text)
    # Colour and size words: only the target's, its landmarks', the distractor's or a source's.
    allowed = {*target.get("colors", [target["color"]]), frame.not_color}
    allowed |= {r.color for r in frame.landmarks}
    allowed |= {w for s in scene["sources"] for w in lx.source_words(s)}
    named = [frame.category, *(r.category for r in frame.landmarks)]
    if "distractor" in mentions:
        d = objs[mentions["distractor"]["object_id"]]
        allowed |= set(d.get("colors", [d["color"]]))
        named.append(d["category"])
    allowed |= {w for c in named for noun in NOUNS[c] for w in noun.split()}  # "orange juice"
    words = [w for t in tokens(text) for w in t.split("-")]
    assert {w for w in words if w in PALETTE} <= allowed, rec["text"]
    said_sizes = {SIZE_TOKENS[w] for w in words if w in SIZE_TOKENS}
    assert said_sizes <= {frame.size} | {r.size for r in frame.landmarks}, rec["text"]
    # The destination is named; structure tags say what the text does.
    if frame.destination is not None and clean:
        dest = graph.sources[frame.destination]
        names = [f"{w} " for w in BOX_WORDS[frame.destination]] if dest["kind"] == "box" \
            else [w for w in lx.KIND_WORDS[dest["kind"]]]
        assert any(n in text for n in names), rec["text"]
    sentences = [s for s in re.split(r"[.?!](?:\s+|$)", rec["text"]) if s.strip()]
    assert ("verbose" in tags) == (len(sentences) > 1), rec["text"]
    assert ("place_first" in tags) == rec["template"].startswith("v2:place_first")


def test_the_check_catches_a_false_region_and_a_false_distractor():
    scene = box_scene([("o0", "mug", "red", "small", "tl", -0.15, 0.1),
                       ("o1", "mug", "red", "small", "br", 0.0, 0.0)])
    rec = next(r for r in instructions_for_scene(scene, InstructConfig(phrasing="v2"), 0, CREATED)
               if r["target_id"] == "o0")
    check_v2(rec, scene)
    wrong = {**rec, "tags": sorted({*rec["tags"], "in_surface_position"}),
             "mentions": {**rec["mentions"], "region": "front_right_corner"}}
    with pytest.raises(AssertionError):
        check_v2(wrong, scene)
    wrong = {**rec, "tags": sorted({*rec["tags"], "distractor"}),
             "mentions": {**rec["mentions"], "distractor": {"object_id": "o0", "via": "source"}}}
    with pytest.raises(AssertionError):
        check_v2(wrong, scene)


CATS = ["mug", "marker", "jenga_block", "book", "domino", "ball", "sponge", "remote"]
quaternions = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: sum(x * x for x in q) > 0.1).map(
    lambda q: [x / math.sqrt(sum(y * y for y in q)) for x in q])
synthetic = st.lists(st.tuples(
    st.sampled_from(CATS), st.sampled_from(["red", "blue", "green"]),
    st.sampled_from(["small", "medium", "large"]), st.sampled_from(["tl", "tr", "bl", "br"]),
    st.floats(-0.17, 0.17), st.floats(-0.13, 0.13),
    st.tuples(st.floats(0.03, 0.2), st.floats(0.005, 0.1), st.floats(0.005, 0.1)), quaternions),
    min_size=1, max_size=14)


@settings(max_examples=120, deadline=None)
@given(synthetic, st.integers(0, 2**31 - 1), st.floats(0, 0.5))
def test_v2_properties_on_synthetic_box_scenes(objects, seed, ambiguous_rate):
    scene = box_scene([(f"o{i}", *o[:6]) for i, o in enumerate(objects)])
    for obj, o in zip(scene["objects"], objects):
        obj["extent"], obj["orientation"] = list(o[6]), o[7]
    cfg = InstructConfig(per_target=3, seed=seed, ambiguous_rate=ambiguous_rate,
                         typo_rate=0.2, casual_rate=0.2, destination_rate=0.5, phrasing="v2")
    records = instructions_for_scene(scene, cfg, seed % 97, CREATED)
    assert len(records) == 3 * len(objects)
    for rec in records:
        check_v2(rec, scene)
    assert instructions_for_scene(scene, cfg, seed % 97, CREATED) == records


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 2**31 - 1))
def test_v2_properties_on_real_scenes_of_both_layouts(small_dataset, seed):
    cfg = InstructConfig(per_target=2, seed=seed, phrasing="v2")
    scenes = Dataset(small_dataset).scenes() + Dataset(FIXTURE).scenes()
    assert {s["layout"] for s in scenes} == {"boxes", "room"}
    for scene in scenes:
        for rec in instructions_for_scene(scene, cfg, 7, CREATED):
            check_v2(rec, scene)


def test_phrasing_is_checked_and_the_cli_knows_the_same_ones(cli, tmp_path):
    assert scenegen_cli.PHRASINGS == instruct.PHRASINGS
    with pytest.raises(ValueError, match="phrasing must be one of v1, v2"):
        InstructConfig(phrasing="v3")
    r = cli("--scenes", 1, "--out", tmp_path / "x", "--phrasing", "v2", "--quiet")
    assert r.code == 2 and "--instructions" in r.err
    r = cli("instruct", _copy_fixture(tmp_path), "--phrasing", "v3")
    assert r.code == 2


def test_main_command_forwards_the_phrasing(cli, tmp_path):
    out = tmp_path / "d"
    r = cli("--scenes", 2, "--out", out, "--instructions", 1, "--phrasing", "v2", "--width", 160,
            "--height", 120, "--box-objects", "4-6", "--quiet")
    assert r.code == 0
    assert {i["annotator"] for i in Dataset(out).instructions()} == {"template-v2"}
    assert Dataset(out).manifest["instructions"]["phrasing"] == "v2"


# --------------------------------------------------------------------------- a generated dataset
@pytest.fixture(scope="module")
def mixed_20(tmp_path_factory) -> Path:
    """``scenegen --scenes 20 --layout mixed``, through the console script."""
    out = tmp_path_factory.mktemp("v2") / "mixed20"
    r = run_subprocess("--scenes", 20, "--layout", "mixed", "--out", out, "--workers", 2, "--quiet")
    assert r.returncode == 0, r.stderr
    return out


def _instruct_copy(src: Path, dest: Path, *args) -> list[dict]:
    shutil.copytree(src, dest)
    r = run_subprocess("instruct", dest, *args, "--quiet")
    assert r.returncode == 0, r.stderr
    return Dataset(dest).instructions()


def test_v2_on_a_generated_dataset(mixed_20, tmp_path):
    v2 = _instruct_copy(mixed_20, tmp_path / "a", "--phrasing", "v2")
    again = _instruct_copy(mixed_20, tmp_path / "b", "--phrasing", "v2")
    assert _sha(tmp_path / "a" / "instructions.jsonl") == _sha(tmp_path / "b" / "instructions.jsonl")
    assert v2 == again  # deterministic across processes (hash seeds differ)
    v1 = _instruct_copy(mixed_20, tmp_path / "c", "--phrasing", "v1")
    assert validate_dataset(tmp_path / "a", check_images=False) == []
    m = Dataset(tmp_path / "a").manifest["instructions"]
    assert m["generator"] == "template-v2" and m["phrasing"] == "v2" and m["count"] == len(v2)
    scenes = {s["scene_id"]: s for s in Dataset(tmp_path / "a").scenes()}
    for rec in v2:
        check_v2(rec, scenes[rec["scene_id"]])
    # Same targets and frames' candidates per target; longer, people-like texts.
    assert [(r["scene_id"], r["target_id"]) for r in v1] == [(r["scene_id"], r["target_id"]) for r in v2]
    n1 = np.array([len(tokens(r["text"])) for r in v1])
    n2 = np.array([len(tokens(r["text"])) for r in v2])
    assert np.median(n2) >= 1.5 * np.median(n1) and 18 <= np.median(n2) <= 30, (
        np.median(n1), np.median(n2))
    assert np.percentile(n2, 90) <= 40 and (n2 <= 12).mean() >= 0.05  # some short ones stay
    assert len({r["text"] for r in v2}) / len(v2) >= 0.95
    share = {t: np.mean([t in r["tags"] for r in v2]) for t in
             ("shape", "place_first", "distractor", "in_surface_position", "verbose", "appearance",
              "color_variant", "hedge")}
    assert all(s >= 0.03 for s in share.values()), share
    assert np.mean([r["unique"] for r in v2]) >= 0.8
