"""World v2 builds each object (and each box and piece of furniture) as one compound rigid body.

The compound form must look exactly like the chain of fixed links it replaces (every part's own
colour and texture) and settle as a single rigid body.  Real PyBullet, real catalogue models.
"""
from __future__ import annotations

import numpy as np
import pytest

from scenegen import scene
from scenegen._pybullet import pybullet as p
from scenegen.assets.catalogue import sample_object
from scenegen.bodies import box_part, create_body, textured_body
from scenegen.config import GenConfig
from scenegen.sim import Sim


@pytest.fixture
def cid():
    c = p.connect(p.DIRECT)
    yield c
    p.disconnect(physicsClientId=c)


def _render(cid):
    """RGB (64, 64, 3) and body ids (64, 64) of a close top-down view of the origin."""
    view = p.computeViewMatrix([0.05, -0.12, 0.45], [0, 0, 0], [0, 0, 1])
    proj = p.computeProjectionMatrixFOV(40, 1.0, 0.05, 3.0)
    _, _, rgba, _, seg = p.getCameraImage(64, 64, view, proj, lightDirection=[0.3, -0.4, 0.85],
                                          renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
    rgb = np.asarray(rgba, np.uint8).reshape(64, 64, 4)[:, :, :3].astype(int)
    return rgb, np.asarray(seg).reshape(64, 64) & 0xFFFFFF


def _spec(category: str, model_part: str | None = None, seed: int = 0):
    rng = np.random.default_rng(seed)
    spec = sample_object(rng, categories=(category,))
    while model_part is not None and model_part not in spec.model:
        spec = sample_object(rng, categories=(category,))
    return spec


@pytest.mark.parametrize("category,model", [
    ("calculator", None),  # procedural: a body and its keys, 14 parts in two colours
    ("ketchup", "/ketchup"),  # a textured mesh whose .mtl names its image
    ("ketchup", "blue_ketchup"),  # a mesh drawn in a flat colour
    ("duck", "v1:duck"),  # pybullet_data's duck, tinted one colour
    ("teapot", None),  # MyoSuite's untextured STL teapot, tinted one colour
    ("moka_pot", None),  # a multi-part mesh whose extra parts are visual only
])
def test_a_compound_body_looks_like_the_chain_of_links_it_replaces(cid, category, model):
    spec = _spec(category, model)
    assert len(spec.parts) >= 1
    images = []
    for compound in (False, True):
        uid = create_body(cid, spec.parts, 0.0, (0, 0, 0), compound=compound)
        images.append((*_render(cid), uid))
        p.removeBody(uid, physicsClientId=cid)
    (rgb_l, ids_l, uid_l), (rgb_c, ids_c, uid_c) = images
    own_l, own_c = ids_l == uid_l, ids_c == uid_c
    assert own_l.sum() > 60  # in view: a 6 cm duck covers about 90 of the 4,096 pixels
    assert (own_l == own_c).mean() > 0.995  # the same silhouette
    both = own_l & own_c
    assert np.abs(rgb_l[both] - rgb_c[both]).mean() < 2.0  # the same colours and textures


def test_a_textured_compound_body_carries_the_texture_on_every_part(cid):
    parts = [box_part((0.05, 0.05, 0.01), (0.8, 0.6, 0.4, 1.0), (-0.06, 0, 0)),
             box_part((0.05, 0.05, 0.01), (0.8, 0.6, 0.4, 1.0), (0.06, 0, 0))]
    renders = []
    for compound in (False, True):
        uid = textured_body(cid, parts, "wood grain", (0, 0, 0), compound=compound)
        renders.append(_render(cid)[0])
        p.removeBody(uid, physicsClientId=cid)
    plain = create_body(cid, parts, 0.0, (0, 0, 0), compound=True)
    flat, ids = _render(cid)
    p.removeBody(plain, physicsClientId=cid)
    assert np.abs(renders[0] - renders[1]).mean() < 2.0
    columns = np.arange(64)[None, :]
    for half in (columns < 32, columns >= 32):  # each part shows the grain, not its flat colour
        own = (ids == plain) & half
        assert own.sum() > 100
        assert np.abs(renders[1][own] - flat[own]).mean() > 8


def test_a_compound_object_is_one_rigid_body_that_settles(cid):
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    create_body(cid, [box_part((0.5, 0.5, 0.01), (0.5, 0.5, 0.5, 1))], 0.0, (0, 0, -0.01),
                compound=True)
    spec = _spec("moka_pot")
    uid = create_body(cid, spec.parts, spec.mass, (0, 0, max(spec.extent) / 2 + 0.02),
                      compound=True)
    assert p.getNumJoints(uid, physicsClientId=cid) == 0 < len(spec.parts) - 1
    assert abs(p.getDynamicsInfo(uid, -1, physicsClientId=cid)[0] - spec.mass) < 1e-9
    for _ in range(480):
        p.stepSimulation(physicsClientId=cid)
    pos, _ = p.getBasePositionAndOrientation(uid, physicsClientId=cid)
    lin, _ = p.getBaseVelocity(uid, physicsClientId=cid)
    assert np.isfinite(pos).all() and np.linalg.norm(lin) < 0.01 and 0 < pos[2] < 0.2


@pytest.mark.parametrize("layout", ["boxes", "room"])
def test_world_v2_scenes_hold_only_single_bodies_and_v1_keeps_its_links(layout):
    joints = {}
    for world in ("v1", "v2"):
        sim = Sim()
        try:
            rec, _rgb, mask = scene.build_scene(sim, GenConfig(layout=layout, world=world), 3)
            bodies = [p.getBodyUniqueId(i, physicsClientId=sim.cid)
                      for i in range(p.getNumBodies(physicsClientId=sim.cid))]
            joints[world] = [p.getNumJoints(b, physicsClientId=sim.cid) for b in bodies]
        finally:
            sim.close()
        assert rec["objects"] and mask.max() > 0
    assert max(joints["v1"]) > 0  # the boxes' walls and the furniture are links in v1
    assert max(joints["v2"]) == 0
