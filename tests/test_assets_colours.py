"""The colour rule of scenegen/assets/colours.py on objects whose colour is known, rendered by PyBullet."""
from __future__ import annotations

import numpy as np
import pytest

from scenegen._pybullet import pybullet as p
from scenegen.assets import colours
from scenegen.assets.catalogue import colour_table, world_categories
from scenegen.catalogue import PALETTE, Part, _finish, _rgba, size_class


@pytest.fixture(scope="module")
def cid():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(physicsClientId=c)


def test_every_palette_colour_names_itself_with_world_v1s_jitter():
    rng = np.random.default_rng(0)
    for name, rgb in PALETTE.items():
        for _ in range(300):  # _rgba's jitter: +-0.04 per channel, clipped
            jittered = np.clip(np.array(rgb) + rng.uniform(-0.04, 0.04, 3), 0, 1)
            assert colours.name_of(colours.srgb_to_lab(jittered)) == name, (name, jittered)


@pytest.mark.parametrize("rgb, name", [
    ((0.0, 0.0, 1.0), "blue"), ((0.05, 0.05, 0.3), "blue"), ((0.5, 0.75, 0.95), "blue"),
    ((0.5, 0.05, 0.05), "red"), ((1.0, 0.0, 0.0), "red"), ((0.82, 0.71, 0.55), "brown"),
    ((0.6, 0.4, 0.2), "brown"), ((0.35, 0.2, 0.18), "brown"), ((0.96, 0.94, 0.86), "white"),
    ((0.75, 0.65, 0.9), "purple"), ((1.0, 0.75, 0.8), "pink"), ((0.05, 0.3, 0.1), "green"),
    ((0.85, 0.65, 0.13), "yellow"), ((1.0, 0.55, 0.0), "orange"), ((0.02, 0.02, 0.05), "black"),
    ((0.3, 0.3, 0.3), "grey"),
])
def test_everyday_colours_get_the_word_people_use(rgb, name):
    assert colours.name_of(colours.srgb_to_lab(np.array(rgb))) == name


@pytest.mark.parametrize("name", list(PALETTE))
def test_a_flat_box_renders_as_its_palette_colour(cid, name):
    box = Part("box", (0.03, 0.02, 0.015), (*PALETTE[name], 1.0))
    px = colours.render_pixels(cid, [box], (0.06, 0.04, 0.03))
    assert len(px) > 1000
    assert colours.colour_names(colours.dominant_colours(px)) == [name]


def test_a_two_tone_object_carries_both_colours(cid):
    halves = [Part("box", (0.03, 0.02, 0.015), (*PALETTE["white"], 1.0), (-0.03, 0, 0)),
              Part("box", (0.03, 0.02, 0.015), (*PALETTE["blue"], 1.0), (0.03, 0, 0))]
    shares = colours.dominant_colours(colours.render_pixels(cid, halves, (0.12, 0.04, 0.03)))
    assert sorted(colours.colour_names(shares)) == ["blue", "white"]
    assert all(abs(s - 0.5) < 0.1 for n, s in shares if n in ("blue", "white"))


def test_a_small_accent_is_not_a_colour_of_the_object(cid):
    parts = [Part("box", (0.04, 0.03, 0.02), (*PALETTE["green"], 1.0)),
             Part("box", (0.005, 0.005, 0.002), (*PALETTE["red"], 1.0), (0, 0, 0.021))]
    assert colours.colour_names(colours.dominant_colours(
        colours.render_pixels(cid, parts, (0.08, 0.06, 0.04)))) == ["green"]


def _builder_cases():
    for cat in world_categories().values():
        for model in cat.models:
            if model.build is not None:
                yield cat, model


def test_procedural_objects_render_as_the_colours_they_are_built_with(cid):
    """The rule on pixels agrees with the colours sampling records for a builder's object: the
    colour it was built with is seen, and part_colours' surface shares match the pixels'."""
    rng = np.random.default_rng(7)
    checked = 0
    for cat, model in _builder_cases():
        for colour in sorted({model.colours[0], str(rng.choice(model.colours))}):
            length = float(rng.uniform(*cat.length))
            asset, parts = model.build(cat, rng, length, colour, _rgba(rng, colour))
            spec = _finish(cat, colour, size_class(cat, length), asset, parts, rng)
            recorded = colours.part_colours(spec.parts, colour)
            shares = dict(colours.dominant_colours(
                colours.render_pixels(cid, spec.parts, spec.extent)))
            seen = colours.colour_names(sorted(shares.items(), key=lambda t: -t[1]))
            assert recorded[0] == colour and colour in seen, (model.id, colour, shares)
            for name in recorded:  # every recorded colour is plainly visible
                assert shares.get(name, 0.0) >= 0.1, (model.id, name, recorded, shares)
            for name in seen:  # and every plainly dominant one is recorded
                assert name in recorded or shares[name] < 0.3, (model.id, name, recorded, shares)
            checked += 1
    assert checked >= len(list(_builder_cases()))


def test_part_colours_put_the_built_colour_first_and_add_large_second_colours():
    white, black = (*PALETTE["white"], 1.0), (*PALETTE["black"], 1.0)
    body = Part("box", (0.05, 0.03, 0.01), white)
    screen = Part("box", (0.045, 0.027, 0.0008), black, (0, 0, 0.011))
    cap = Part("box", (0.002, 0.002, 0.002), black)
    assert colours.part_colours([body, screen], "white") == ("white", "black")
    assert colours.part_colours([body, cap], "white") == ("white",)


def test_every_mesh_model_has_committed_colours():
    from scenegen.assets.library import available
    table = colour_table()
    for m in available():
        if m.tint:  # drawn in its category's colours: tests/test_assets_catalogue.py
            assert m.id not in table
            continue
        row = table[m.id]
        assert row["colors"] and set(row["colors"]) <= set(PALETTE)
        shares = dict(row["shares"])
        assert all(shares[c] >= colours.MIN_SHARE for c in row["colors"][1:])


def test_recomputing_a_few_models_matches_the_committed_table():
    ids = ["libero:stable_hope_objects/ketchup", "libero:turbosquid_objects/white_yellow_mug",
           "libero:stable_scanned_objects/red_akita_black_bowl", "pybullet_data:soccerball.obj+texture"]
    fresh = colours.compute(ids)
    table = colour_table()
    for mid in ids:
        assert fresh[mid] == table[mid], mid
    assert fresh[ids[1]]["colors"] == ["white", "yellow"]  # the two-tone mug carries both
    assert fresh[ids[2]]["colors"] == ["red"]  # an untextured red bowl is red
