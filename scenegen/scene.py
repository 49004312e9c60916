"""One scene from (config, index): build the stage, drop objects, settle, render, label.

Every random choice draws from ``rng = default_rng(scene_seed(cfg.seed, index))``, created here
and passed down; nothing touches global random state, so a scene is reproducible from its record.
"""
from __future__ import annotations

import numpy as np
from ._pybullet import pybullet as p

from . import camera_effects, labels
from .bodies import create_body
from .config import GenConfig, split_block
from .layouts import get_layout
from .layouts.base import Stage, Surface
from .sim import Sim
from .worlds import get_world

MIN_PIXELS = 12  # below this an object is a few pixels of noise, not a candidate
MAX_OBJECTS = 254  # mask values are uint8: k + 1 for object o<k>


def scene_seed(base_seed: int, index: int) -> int:
    return int(np.random.SeedSequence([base_seed, index]).generate_state(1)[0])


def scene_id(index: int) -> str:
    return f"s{index:06d}"


def split_of(base_seed: int, index: int, splits) -> str:
    """Block-wise seeded assignment: exact shares per block, independent of the dataset size."""
    per_block = split_block(splits)
    block = sum(per_block)
    labels_ = [name for name, k in zip(("train", "val", "test"), per_block) for _ in range(k)]
    order = np.random.default_rng([base_seed, index // block, 0x5917]).permutation(block)
    return labels_[int(order[index % block])]


def _quat_yaw_tilt(rng: np.random.Generator) -> tuple[float, ...]:
    """Random yaw; a third of objects start on their side for variety in how they lie."""
    yaw = rng.uniform(0, 2 * np.pi)
    roll = float(rng.choice([0.0, np.pi / 2])) if rng.uniform() < 0.33 else 0.0
    return tuple(p.getQuaternionFromEuler([roll, 0.0, yaw]))


def _rot(q) -> np.ndarray:
    return np.asarray(p.getMatrixFromQuaternion(q)).reshape(3, 3)


def _place(spec, surface: Surface, orn, placed, rng) -> np.ndarray | None:
    """A start position whose box misses all placed boxes (no interpenetration at the start).

    ``placed`` holds world AABBs (lo, hi).  Tries a few spots, taking the lowest free height at
    each; gives up (None) if the object cannot fit below the surface's clearance.
    """
    corners = spec.corners @ _rot(orn).T  # (M, 3) rotated, relative to the body origin
    lo_rel, hi_rel = corners.min(0), corners.max(0)
    half_xy = (hi_rel - lo_rel)[:2] / 2
    cxr, cyr = ((hi_rel + lo_rel) / 2)[:2]
    best = None
    for _ in range(12):
        room = np.array(surface.half) - half_xy
        if (room < 0).any():
            return None
        x = surface.center[0] + rng.uniform(-room[0], room[0]) - cxr
        y_lo = -room[1]
        y_hi = -room[1] + 2 * room[1] * surface.spawn_front
        y = surface.center[1] + rng.uniform(y_lo, y_hi) - cyr
        z_floor = surface.z + 0.002 - lo_rel[2]
        z = z_floor
        for lo, hi in placed:
            if (x + lo_rel[0] < hi[0] and x + hi_rel[0] > lo[0]
                    and y + lo_rel[1] < hi[1] and y + hi_rel[1] > lo[1]):
                z = max(z, hi[2] + 0.003 - lo_rel[2])
        if z + hi_rel[2] > surface.z + surface.clearance:
            continue
        if best is None or z < best[2]:
            best = np.array([x, y, z])
        if z == z_floor:
            break
    return best


def build_scene(sim: Sim, cfg: GenConfig, index: int):
    """Simulate and render scene ``index``.

    Returns (record, rgb (H, W, 3) uint8, mask (H, W) uint8 where pixel value k + 1 is object
    "o<k>").  Each box in the record is a pure function of that mask (``labels.bbox_from_mask``).
    """
    seed = scene_seed(cfg.seed, index)
    rng = np.random.default_rng(seed)
    sim.reset()
    world = get_world(cfg.world)
    sample_object = world.sampler()
    stage: Stage = get_layout(cfg.layout, cfg.world)(sim.cid, rng, cfg)
    pool = world.category_pool(rng, stage.n_objects)
    kw = {} if pool is None else {"categories": pool}
    surfaces = [(src, s) for src in stage.sources for s in src.surfaces]
    areas = np.array([s.area for _, s in surfaces])
    placed, bodies = [], []
    for k in range(stage.n_objects):
        src, surf = surfaces[int(rng.choice(len(surfaces), p=areas / areas.sum()))]
        cap = surf.clearance * 0.9
        if stage.max_object_length is not None:
            cap = min(cap, stage.max_object_length)
        spec = sample_object(rng, max_length=cap, **kw)
        orn = _quat_yaw_tilt(rng)
        pos = _place(spec, surf, orn, placed, rng)
        if pos is None:
            continue
        corners = spec.corners @ _rot(orn).T + pos
        placed.append((corners.min(0), corners.max(0)))
        uid = create_body(sim.cid, spec.parts, spec.mass, pos, orn, compound=world.compound_bodies)
        bodies.append((f"o{k}", uid, spec))
    steps, at_rest = sim.settle([b[1] for b in bodies], cfg.settle_max_steps, cfg.settle_speed)
    kept, removed = [], 0
    for oid, uid, spec in bodies:
        pos, orn = sim.pose(uid)
        home = next(((src, s) for src, s in surfaces if s.contains(pos)), None)
        if home is None:  # fell out, or ended up on no source
            sim.remove(uid)
            removed += 1
            continue
        kept.append((oid, uid, spec, pos, orn, home))
    rgb, seg = sim.render(stage.camera, stage.light, cfg.shadows)
    # Noise and blur touch the image only, from their own generator: poses, masks and boxes
    # below come from ``seg`` and are the same with them on or off.
    rgb = camera_effects.apply(rgb, seed, cfg.camera_noise, cfg.blur)
    ids = labels.object_ids(seg)
    mask = np.zeros(ids.shape, dtype=np.uint8)  # 0 = no object; k + 1 = object "o<k>"
    objects, occluded = [], []
    for oid, uid, spec, pos, orn, (src, surf) in kept:
        world_pts = spec.points @ _rot(orn).T + np.asarray(pos)
        own = ids == uid  # (H, W) this object's visible pixels
        bbox, pixels = labels.bbox_from_mask(own)
        mask[own] = int(oid[1:]) + 1
        vf = labels.visible_fraction(world_pts, ids, uid, stage.camera) if pixels else 0.0
        rec = {"object_id": oid, "category": spec.category, "color": spec.color,
               "size": spec.size, "asset": spec.asset, "source_id": src.source_id,
               "surface_id": surf.surface_id, "bbox": bbox, "pixels": pixels,
               "visible_fraction": round(vf, 4),
               "position": [round(float(v), 5) for v in pos],
               "orientation": [round(float(v), 6) for v in orn],
               "extent": [round(v, 4) for v in spec.extent]}
        if world.name != "v1":  # v1's records stay as they were, byte for byte
            rec["colors"] = list(getattr(spec, "colors", ()) or (spec.color,))
            rec["model"] = getattr(spec, "model", "") or spec.asset
        candidate = pixels >= MIN_PIXELS and vf >= cfg.min_visible
        (objects if candidate else occluded).append(rec)
    record = {
        "scene_id": scene_id(index), "index": index, "seed": seed, "layout": stage.layout,
        "split": split_of(cfg.seed, index, cfg.splits), "image": f"images/{scene_id(index)}.png",
        "mask": f"masks/{scene_id(index)}.png",
        "width": cfg.width, "height": cfg.height, "camera": stage.camera.to_record(),
        "light": stage.light, "scenery": stage.scenery,
        "sources": [_source_record(src, stage) for src in stage.sources],
        "objects": objects, "occluded": occluded,
        "sim": {"settle_steps": steps, "at_rest": at_rest, "removed": removed,
                "requested": stage.n_objects, "placed": len(bodies)},
    }
    if world.name != "v1":
        record["world"] = world.name
    return record, rgb, mask


def _source_record(src, stage: Stage) -> dict:
    boxes = []
    surfaces = []
    for s in src.surfaces:
        box = labels.projected_bbox(s.region_corners(src.box_height), stage.camera)
        if box is not None:
            boxes.append(box)
        surfaces.append({"surface_id": s.surface_id, "name": s.name, "bbox": box,
                         "height": round(s.z, 4), "clearance": round(s.clearance, 4),
                         "center": [round(float(c), 5) for c in s.center],
                         "half": [round(float(h), 5) for h in s.half]})
    if not boxes:
        raise RuntimeError(f"layout bug: source {src.source_id} is outside the camera's view")
    return {"source_id": src.source_id, "name": src.name, "kind": src.kind,
            "bbox": labels.union_bbox(boxes),
            "surfaces": surfaces, **src.attributes}
