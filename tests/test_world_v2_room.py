"""World v2's room: new furniture, clutter, textured floors and walls, varied lights (real
PyBullet scenes)."""
from __future__ import annotations

import numpy as np
import pytest

from scenegen import textures
from scenegen.config import GenConfig
from scenegen.layouts import room_v2
from scenegen.language import lexicon as lx
from scenegen.scene import build_scene
from scenegen.sim import Sim


@pytest.fixture(scope="module")
def sim():
    s = Sim()
    yield s
    s.close()


@pytest.fixture(scope="module")
def v2_rooms(sim, tmp_path_factory):
    cfg = GenConfig(layout="room", world="v2", seed=31, width=320, height=240)
    return [build_scene(sim, cfg, i) for i in range(6)]


def test_pieces_cover_every_kind_with_distinct_names():
    seen = set()
    for seed in range(200):
        pieces = room_v2._pick_pieces(np.random.default_rng(seed), 5)
        kinds = [k for k, _ in pieces]
        assert len(set(pieces)) == 5
        assert all(kinds.count(k) <= 1 for k in room_v2.ONE_ONLY)
        seen.update(kinds)
    assert seen == set(room_v2.BUILDERS)
    assert {"sofa", "counter", "desk", "sideboard"} <= seen


def test_every_kind_and_material_has_words():
    for kind, materials in room_v2.KIND_MATERIALS.items():
        assert kind in lx.KIND_WORDS, kind
    for kind in room_v2.BUILDERS:
        rng = np.random.default_rng(0)
        _, surfaces, _ = room_v2.BUILDERS[kind](rng, 0.6, 0.45, (0.5, 0.5, 0.5, 1.0))
        for _, name, *_ in surfaces:
            assert name in lx.SURFACE_WORDS or name == "top", (kind, name)


def test_rooms_hold_the_worlds_clutter_on_the_furniture(v2_rooms):
    lo, hi = GenConfig(world="v2").room_objects
    for record, rgb, mask in v2_rooms:
        assert lo <= record["sim"]["requested"] <= hi
        assert record["world"] == "v2"
        assert record["scenery"]["floor"] in textures.FLOORS
        assert record["scenery"]["wall"] in textures.WALLS
        assert record["light"]["tint"] in room_v2.LIGHT_TINTS
        sources = {s["source_id"]: s for s in record["sources"]}
        for obj in record["objects"]:
            surf = next(s for s in sources[obj["source_id"]]["surfaces"]
                        if s["surface_id"] == obj["surface_id"])
            # resting on its surface, within its rectangle
            assert obj["position"][2] >= surf["height"] - 0.02
            for axis in (0, 1):
                assert abs(obj["position"][axis] - surf["center"][axis]) <= surf["half"][axis] + 0.03


def _floor_detail(rgb: np.ndarray) -> float:
    """Fine detail in the bottom rows (the floor nearest the camera): the mean step between
    neighbouring pixels.  Smooth shading and the odd furniture edge add little to it."""
    rows = rgb[-rgb.shape[0] // 10:].astype(float).mean(-1)
    return float(np.abs(np.diff(rows, axis=1)).mean())


def test_the_floor_is_textured_and_v1s_is_flat(sim):
    v1 = [build_scene(sim, GenConfig(layout="room", world="v1", seed=s, width=320,
                                     height=240), 0) for s in range(4)]
    v2 = [build_scene(sim, GenConfig(layout="room", world="v2", seed=s, width=320,
                                     height=240), 0) for s in range(4)]
    flat = max(_floor_detail(rgb) for _, rgb, _ in v1)
    textured = [_floor_detail(rgb) for _, rgb, _ in v2]
    assert sum(t > 2 * flat for t in textured) >= 3, (flat, textured)


def test_textures_are_pure_functions_of_their_names(tmp_path, monkeypatch):
    a = textures.luminance("planks", np.random.default_rng(textures._seed("planks")))
    b = textures.luminance("planks", np.random.default_rng(textures._seed("planks")))
    assert np.array_equal(a, b)
    for name in textures.UNIT:
        lum = textures.luminance(name, np.random.default_rng(textures._seed(name)))
        assert lum.shape == (textures.SIZE, textures.SIZE)
        assert 0.1 < lum.min() and lum.max() < 1.1, name  # seams are dark, never black
    # a tile repeats without a seam: its noise wraps (last column next to the first)
    n = textures._noise(np.random.default_rng(0), 8)
    step = np.abs(np.diff(n, axis=1)).max()
    assert np.abs(n[:, -1] - n[:, 0]).max() <= 2 * step


def test_texture_files_are_written_once_and_atomically(tmp_path, monkeypatch):
    monkeypatch.setenv("FETCHLAB_CACHE", str(tmp_path))
    textures.texture_path.cache_clear()
    textures.plane_mesh.cache_clear()
    try:
        png = textures.texture_path("tiles")
        mesh = textures.plane_mesh(2.0, 1.0, 0.5, cells=4)
        assert png.startswith(str(tmp_path)) and mesh.startswith(str(tmp_path))
        lines = open(mesh).read().splitlines()
        assert sum(line.startswith("v ") for line in lines) == 25
        assert sum(line.startswith("f ") for line in lines) == 32
        uvs = [tuple(map(float, line.split()[1:])) for line in lines if line.startswith("vt ")]
        assert max(u for u, _ in uvs) == pytest.approx(4.0)  # 2 m / 0.5 m a tile
        assert not [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]
    finally:
        textures.texture_path.cache_clear()
        textures.plane_mesh.cache_clear()


def test_every_surface_has_room_even_on_squeezed_pieces(sim):
    # Five wide pieces are squeezed to fit the view; their insets once left a sofa's seat a
    # negative width, and the scene's surface draw failed.
    cfg = GenConfig(layout="room", world="v2", room_sources=(5, 5), width=160, height=120)
    from scenegen.layouts import get_layout
    from scenegen.scene import scene_seed
    for i in range(60):
        sim.reset()
        stage = get_layout("room", "v2")(sim.cid, np.random.default_rng(scene_seed(0, i)), cfg)
        for src in stage.sources:
            for surf in src.surfaces:
                assert min(surf.half) > 0.02, (i, src.name, surf.name, surf.half)


@pytest.mark.parametrize("width", [0.2, 0.3, 0.7])
def test_a_narrow_sofa_keeps_a_seat(width):
    for seed in range(20):
        _, surfaces, extra = room_v2._sofa(np.random.default_rng(seed), width, 0.5,
                                           (0.5, 0.5, 0.5, 1.0))
        ix, iy = extra["inset"]
        assert width / 2 - ix > 0.02 and 0.25 - iy > 0.02
