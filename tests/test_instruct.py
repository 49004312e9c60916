"""Templated instructions: properties over many seeds and both layouts, determinism, the CLI."""
from __future__ import annotations

import hashlib
import json
import shutil

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from lang_helpers import box_scene

from scenegen.catalogue import PALETTE
from scenegen.dataset import Dataset, validate_dataset
from scenegen.language import Frame, InstructConfig, SceneGraph, instructions_for_scene, resolve
from scenegen.language.frames import resolve_ref
from scenegen.language.realise import BOX_WORDS, NOUNS, SIZE_WORDS
from scenegen.language.stats import tokens

SIZE_TOKENS = {w: size for size, words in SIZE_WORDS.items() for w in words}


def destination_forms(scene: dict, source_id: str) -> list[str]:
    src = next(s for s in scene["sources"] if s["source_id"] == source_id)
    if src["kind"] == "box":
        return [f"the {w} box" for w in BOX_WORDS[source_id]]
    return [f"the {src['name']}"]


def check_instruction(rec: dict, scene: dict) -> None:
    """Every property the issue names, for one instruction."""
    graph = SceneGraph(scene)
    frame = Frame.from_dict(rec["frame"])
    fits = resolve(frame, graph)
    target = graph.nodes[rec["target_id"]]
    assert rec["matches"] == sorted(fits) and rec["target_id"] in fits
    if rec["unique"]:
        assert fits == {rec["target_id"]}, rec
        assert "ambiguous" not in rec["tags"]
    else:
        assert len(fits) >= 2 and "ambiguous" in rec["tags"]
    # The frame asserts only what is true of the target; a negated colour is one it lacks.
    # (a two-tone object of world v2 shows two colours: either may be said)
    assert (frame.color is None or target.shows(frame.color)) and frame.size in (None, target.size)
    assert frame.source in (None, target.source_id) and frame.surface in (None, target.surface_id)
    assert frame.not_color is None or not target.shows(frame.not_color)
    for ref in frame.landmarks:
        assert len(resolve_ref(ref, graph)) == 1  # landmarks are named unambiguously
    # The text names no colour or size the target lacks (landmarks, a negation and furniture
    # names such as "grey wagon" may carry their own colour words).
    words = tokens(rec["text"])
    allowed_colours = {frame.color, frame.not_color} | {r.color for r in frame.landmarks}
    allowed_colours |= {w for s in scene["sources"] for w in tokens(s["name"])}
    allowed_colours |= {w for c in [frame.category, *(r.category for r in frame.landmarks)]
                        for noun in NOUNS[c] for w in noun.split()}  # "orange juice"
    assert {w for w in words if w in PALETTE} <= allowed_colours, rec["text"]
    said_sizes = {SIZE_TOKENS[w] for w in words if w in SIZE_TOKENS}
    assert said_sizes <= {frame.size} | {r.size for r in frame.landmarks}, rec["text"]
    # Tags say what the frame uses.
    tags = set(rec["tags"])
    assert ("color" in tags) == (frame.color is not None)
    assert ("negation" in tags) == (frame.not_color is not None)
    assert ("landmark" in tags) == (frame.relation is not None)
    assert ("source" in tags) == (frame.source is not None)
    assert ("position" in tags) == (frame.position is not None)
    assert ("destination" in tags) == (frame.destination is not None)
    # A destination clause names another source, at the end, and never the target's source.
    if frame.destination is not None:
        assert frame.destination != rec["source_id"]
        if "typo" not in tags:
            text = rec["text"].lower().rstrip(".")
            ending = next((f for f in destination_forms(scene, frame.destination)
                           if text.endswith(f)), None)
            assert ending is not None, rec["text"]
            assert not any(f in ending for f in destination_forms(scene, rec["source_id"]))


CATS = ["mug", "duck", "ball", "book", "can"]
COLOURS = ["red", "blue", "green"]
synthetic_objects = st.lists(
    st.tuples(st.sampled_from(CATS), st.sampled_from(COLOURS),
              st.sampled_from(["small", "medium", "large"]), st.sampled_from(["tl", "tr", "bl", "br"]),
              st.floats(-0.16, 0.16), st.floats(-0.12, 0.12)),
    min_size=1, max_size=14)


@settings(max_examples=150, deadline=None)
@given(synthetic_objects, st.integers(0, 2**31 - 1), st.floats(0, 1))
def test_properties_on_synthetic_box_scenes(objects, seed, ambiguous_rate):
    scene = box_scene([(f"o{i}", *o) for i, o in enumerate(objects)])
    cfg = InstructConfig(per_target=3, seed=seed, ambiguous_rate=ambiguous_rate,
                         over_rate=min(0.5, 1 - ambiguous_rate), typo_rate=0.2, casual_rate=0.2,
                         phrasing="v1")  # v1's surface forms; v2's: test_language_v2.py
    records = instructions_for_scene(scene, cfg, base_seed=seed % 97, created_at="2026-01-01T00:00:00Z")
    assert len(records) == 3 * len(objects)
    for rec in records:
        check_instruction(rec, scene)
    again = instructions_for_scene(scene, cfg, base_seed=seed % 97, created_at="2026-01-01T00:00:00Z")
    assert again == records


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 2**31 - 1), st.sampled_from(["boxes", "room"]))
def test_properties_on_real_scenes_of_both_layouts(small_dataset, seed, layout):
    scenes = [s for s in Dataset(small_dataset).scenes() if s["layout"] == layout]
    cfg = InstructConfig(per_target=2, seed=seed, phrasing="v1")
    for scene in scenes[:4]:
        for rec in instructions_for_scene(scene, cfg, 7, "2026-01-01T00:00:00Z"):
            check_instruction(rec, scene)


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_cli_is_deterministic_and_keeps_human_instructions(cli, small_dataset, tmp_path):
    ds_path = tmp_path / "ds"
    shutil.copytree(small_dataset, ds_path)
    scene = Dataset(ds_path).scenes()[0]
    human = {"instruction_id": "h1", "scene_id": scene["scene_id"],
             "target_id": scene["objects"][0]["object_id"],
             "source_id": scene["objects"][0]["source_id"], "text": "the thing on the left",
             "origin": "human", "annotator": "ann7", "tags": [], "split": scene["split"],
             "created_at": "2026-12-01T09:00:00Z"}
    Dataset(ds_path).write_instructions([human])
    r = cli("instruct", ds_path, "--per-target", 2, "--quiet")
    assert r.code == 0 and "1 human or imported kept" in r.out
    first = _sha(ds_path / "instructions.jsonl")
    records = Dataset(ds_path).instructions()
    assert records[0] == human
    n_objects = sum(len(s["objects"]) for s in Dataset(ds_path).scenes())
    assert len(records) == 1 + 2 * n_objects
    assert validate_dataset(ds_path) == []
    assert cli("instruct", ds_path, "--per-target", 2, "--quiet").code == 0
    assert _sha(ds_path / "instructions.jsonl") == first  # same seeds, same bytes; not doubled
    assert cli("instruct", ds_path, "--per-target", 2, "--seed", 1, "--quiet").code == 0
    assert _sha(ds_path / "instructions.jsonl") != first
    m = Dataset(ds_path).manifest
    assert m["instructions"]["seed"] == 1 and m["counts"]["instructions"] == len(records)
    r = cli("instruct", ds_path, "--ambiguous-rate", "1.5")
    assert r.code == 2 and "ambiguous_rate must lie in [0, 1], got 1.5" in r.err
    r = cli("inspect", ds_path)
    assert "mean length" in r.out and "tags (share of instructions)" in r.out


def test_main_command_writes_instructions(cli, tmp_path):
    out = tmp_path / "d"
    r = cli("--scenes", 3, "--out", out, "--instructions", 2, "--width", 160, "--height", 120,
            "--box-objects", "4-6", "--quiet")
    assert r.code == 0 and "templated instructions" in r.out
    ins = Dataset(out).instructions()
    assert len(ins) == 2 * sum(len(s["objects"]) for s in Dataset(out).scenes())
    assert {i["origin"] for i in ins} == {"template"}


@pytest.fixture(scope="session")
def corpus_300(tmp_path_factory):
    """A 300-scene dataset with 3 instructions per target (small images: text needs no pixels)."""
    from scenegen.cli import main
    out = tmp_path_factory.mktemp("corpus") / "d300"
    assert main(["--scenes", "300", "--layout", "mixed", "--seed", "1", "--out", str(out),
                 "--width", "96", "--height", "72", "--box-objects", "5-25",
                 "--instructions", "3", "--phrasing", "v1", "--quiet"]) == 0
    return out  # v1: PFN-PIC's lengths; v2's longer, people-like ones: test_language_v2.py


def test_corpus_variety_on_300_scenes(corpus_300, cli):
    r = cli("inspect", corpus_300, "--json")
    stats = json.loads(r.out)["instructions"]
    assert stats["instructions"] > 5000
    assert 10.0 <= stats["mean_words"] <= 15.0  # PFN-PIC ~14, WRS-PV ~11
    assert stats["vocabulary"] >= 200
    assert stats["distinct_2"] >= 0.01 and stats["distinct_3"] >= 0.04
    assert stats["distinct_texts"] >= 0.9
    assert 0.8 <= stats["unique_share"] <= 0.97
    for tag in ("color", "size", "category_synonym", "landmark", "source", "position",
                "negation", "destination", "ambiguous", "typo"):
        assert stats["tags"].get(tag, 0) >= 0.03, (tag, stats["tags"])
