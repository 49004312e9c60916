"""Real PyBullet scenes: labels agree with the segmentation, objects sit in their sources."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from scenegen import catalogue, labels
from scenegen.bodies import create_body
from scenegen.camera import CameraSpec, project
from scenegen.config import GenConfig
from scenegen.dataset import Dataset
from scenegen.scene import build_scene
from scenegen.sim import Sim


@pytest.fixture(scope="module")
def sim():
    s = Sim()
    yield s
    s.close()


def _inside(inner, outer, tol=0):
    x, y, w, h = inner
    X, Y, W, H = outer
    return X - tol <= x and Y - tol <= y and x + w <= X + W + tol and y + h <= Y + H + tol


def test_boxes_are_a_function_of_the_stored_mask(full_size_dataset):
    ds = Dataset(full_size_dataset)
    checked = 0
    for scene in ds.scenes():
        mask = np.asarray(Image.open(ds.root / scene["mask"]))
        assert mask.shape == (scene["height"], scene["width"])
        for obj in scene["objects"] + scene["occluded"]:
            bbox, pixels = labels.bbox_from_mask(mask == int(obj["object_id"][1:]) + 1)
            assert bbox == obj["bbox"] and pixels == obj["pixels"], obj["object_id"]
            checked += 1
    assert checked > 40


def test_objects_inside_their_sources(full_size_dataset):
    for scene in Dataset(full_size_dataset).scenes():
        sources = {s["source_id"]: s for s in scene["sources"]}
        for obj in scene["objects"]:
            src = sources[obj["source_id"]]
            x, y, w, h = obj["bbox"]
            centre = [x + w / 2, y + h / 2, 1, 1]
            assert _inside(centre, src["bbox"]), (scene["scene_id"], obj["object_id"])
            surface = {s["surface_id"]: s for s in src["surfaces"]}[obj["surface_id"]]
            # Resting on (or stacked above) the recorded support, never below it.
            assert obj["position"][2] >= surface["height"] - 0.02


def test_box_layout_sources_and_camera(sim):
    cfg = GenConfig(layout="boxes", width=320, height=240, box_objects=(12, 12))
    record, rgb, mask = build_scene(sim, cfg, 5)
    assert [s["source_id"] for s in record["sources"]] == ["tl", "tr", "bl", "br"]
    assert record["sources"][0]["name"] == "top left box"
    b = {s["source_id"]: s["bbox"] for s in record["sources"]}
    # The 2x2 grid as seen from above: tl is left of tr and above bl.
    assert b["tl"][0] < b["tr"][0] and b["tl"][1] < b["bl"][1]
    assert rgb.shape == (240, 320, 3) and rgb.dtype == np.uint8
    assert len(record["objects"]) >= 6


@pytest.mark.parametrize("world", ["v1", "v2"])
def test_room_layout_furniture(sim, world):
    kinds, names = set(), set()
    for i in range(12):
        record, _, _ = build_scene(sim, GenConfig(layout="room", width=200, height=150,
                                                  world=world), i)
        assert 2 <= len(record["sources"]) <= 5
        scene_names = [s["name"] for s in record["sources"]]
        assert len(set(scene_names)) == len(scene_names)
        for s in record["sources"]:
            kinds.add(s["kind"])
            names.add(s["name"])
            assert s["name"] == f"{s['material']} {s['kind']}" and s["surfaces"]
        for obj in record["objects"]:
            assert obj["surface_id"] in {x["surface_id"] for s in record["sources"]
                                         if s["source_id"] == obj["source_id"]
                                         for x in s["surfaces"]}
        for s in record["sources"]:
            if s["kind"] == "shelf":
                rows = [x["name"] for x in s["surfaces"]]
                assert len(rows) >= 2 and all(r.endswith("row") for r in rows)
                assert [x["height"] for x in s["surfaces"]] == sorted(x["height"] for x in s["surfaces"])
    if world == "v1":
        assert {"table", "shelf", "wagon", "cabinet"} <= kinds
    else:  # v2 adds a sofa, a counter, a desk and a sideboard
        assert len(kinds) >= 6 and kinds & {"sofa", "counter", "desk", "sideboard"}
    assert len(names) >= 8


def test_mixed_draws_both_layouts(small_dataset):
    layouts = {s["layout"] for s in Dataset(small_dataset).scenes()}
    assert layouts == {"boxes", "room"}


@pytest.mark.parametrize("world, lo, hi", [("v1", 2.0, 5.0), ("v2", 4.0, 12.0)])
def test_room_candidates_per_image_default_is_a_few(sim, world, lo, hi):
    # v1: a few, like WRS-PV's 3.4 an image; v2's rooms are cluttered (5-15 objects asked for)
    counts = [len(build_scene(sim, GenConfig(layout="room", width=160, height=120, world=world),
                              i)[0]["objects"]) for i in range(20)]
    assert lo <= np.mean(counts) <= hi


def test_catalogue_has_15_categories_each_buildable(sim):
    assert len(catalogue.CATEGORIES) >= 15
    rng = np.random.default_rng(0)
    for name, cat in catalogue.CATEGORIES.items():
        assert set(cat.colours) <= set(catalogue.PALETTE)
        sim.reset()
        create_body(sim.cid, [catalogue.Part("box", (1, 1, 0.01), (1, 1, 1, 1))], 0, (0, 0, -0.01))
        spec = catalogue.sample_object(rng, categories=(name,))
        uid = create_body(sim.cid, spec.parts, spec.mass, (0, 0, 0.2))
        sim.settle([uid], 720, 5e-3)
        pos, _ = sim.pose(uid)
        assert 0.0 < pos[2] < 0.2, name  # fell onto the floor and stayed there
    broken = ("random_urdfs/168", "concave_box", "torus_deform")
    for cat in catalogue.CATEGORIES.values():
        asset, parts = cat.build(cat, rng, cat.length[0], cat.colours[0], (1, 0, 0, 1))
        assert not any(b in (p.mesh or "") or b in asset for p in parts for b in broken)


def test_size_classes_are_thirds_of_the_range():
    cat = catalogue.CATEGORIES["mug"]
    lo, hi = cat.length
    assert catalogue.size_class(cat, lo) == "small"
    assert catalogue.size_class(cat, (lo + hi) / 2) == "medium"
    assert catalogue.size_class(cat, hi) == "large"


def _two_cubes(sim, covered: bool):
    sim.reset()
    create_body(sim.cid, [catalogue.Part("box", (1, 1, 0.01), (0.5, 0.5, 0.5, 1))], 0, (0, 0, -0.01))
    cube = catalogue.Part("box", (0.03, 0.03, 0.03), (1, 0, 0, 1))
    target = create_body(sim.cid, [cube], 0, (0, 0, 0.03))
    if covered:  # a thin plate above the left half of the target
        create_body(sim.cid, [catalogue.Part("box", (0.02, 0.06, 0.002), (0, 0, 1, 1))], 0,
                    (-0.02, 0, 0.1))
    cam = CameraSpec((0, 0, 0.6), (0, 0, 0), (0, 1, 0), 30.0, 200, 200)
    light = {"direction": [0, 0, 1], "color": [1, 1, 1], "distance": 2, "ambient": 0.6,
             "diffuse": 0.4, "specular": 0.0}
    rgb, seg = sim.render(cam, light)
    ids = labels.object_ids(seg)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.03, 0.03, (400, 3)) + np.array([0, 0, 0.03])
    return labels.visible_fraction(pts, ids, target, cam), ids, target, cam


def test_visible_fraction_measures_occlusion(sim):
    free, ids, uid, cam = _two_cubes(sim, covered=False)
    half, _, _, _ = _two_cubes(sim, covered=True)
    assert free >= 0.98
    assert 0.3 < half < 0.75  # the plate hides about the left two thirds from this camera
    # The pure projection agrees with PyBullet's rasteriser: projected cube corners frame its mask.
    corners = np.array([[x, y, z] for x in (-.03, .03) for y in (-.03, .03) for z in (0, .06)])
    px, _ = project(corners, cam)
    bbox, _ = labels.bbox_from_mask(ids == uid)
    assert abs(px[:, 0].min() - bbox[0]) <= 1.5 and abs(px[:, 1].min() - bbox[1]) <= 1.5
    assert abs(px[:, 0].max() - (bbox[0] + bbox[2])) <= 1.5


def test_occluded_objects_are_not_candidates(full_size_dataset):
    scenes = Dataset(full_size_dataset).scenes()
    assert all(o["visible_fraction"] >= 0.25 for s in scenes for o in s["objects"])
    assert all(o["visible_fraction"] < 0.25 or o["pixels"] < 12
               for s in scenes for o in s["occluded"])


def test_segmentation_decoding_keeps_ids_above_255():
    raw = np.array([[-1, 300 + (2 << 24)], [7, 256]], dtype=np.int64)
    assert labels.object_ids(raw).tolist() == [[-1, 300], [7, 256]]


def test_fallen_objects_are_removed(sim, monkeypatch):
    """An object that ends up on no source (here: dropped on the floor) is removed."""
    from scenegen import scene as scene_mod
    real_place = scene_mod._place
    calls = []

    def place(spec, surface, orn, placed, rng):
        calls.append(1)
        if len(calls) == 1:
            return np.array([0.75, 0.0, 0.1])  # outside the 2x2 grid, over the bare floor
        return real_place(spec, surface, orn, placed, rng)

    monkeypatch.setattr(scene_mod, "_place", place)
    cfg = GenConfig(layout="boxes", width=160, height=120, box_objects=(6, 6))
    rec = build_scene(sim, cfg, 0)[0]
    assert rec["sim"]["removed"] >= 1
    ids = {o["object_id"] for o in rec["objects"] + rec["occluded"]}
    assert "o0" not in ids
    assert len(ids) + rec["sim"]["removed"] == rec["sim"]["placed"]
