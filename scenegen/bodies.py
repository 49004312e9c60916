"""Build PyBullet bodies from catalogue parts, one body per object, in one of two forms.

- links (world v1): a multibody with a fixed link per part;
- compound (world v2): one rigid body whose collision and visual shapes are arrays, a part per
  entry.  Bullet then solves each object as a single rigid body instead of a Featherstone chain
  of fixed joints: a quarter of the physics time in a 30-object boxes scene
  (benchmarks/profile_scenegen.py).  Each part keeps its own colour and texture (``shapeIndex``).
"""
from __future__ import annotations

from ._pybullet import pybullet as p

from .catalogue import Part, pybullet_data_path

_GEOM = {"box": p.GEOM_BOX, "cylinder": p.GEOM_CYLINDER, "sphere": p.GEOM_SPHERE,
         "mesh": p.GEOM_MESH}


def _shape_args(part: Part, collision: bool) -> dict:
    kind = part.shape
    if kind == "mesh":
        if collision and part.collision_mesh is None:
            return {"shapeType": p.GEOM_BOX, "halfExtents": list(part.box)}
        name = part.collision_mesh if collision else part.mesh
        return {"shapeType": p.GEOM_MESH, "fileName": str(pybullet_data_path() / name),
                "meshScale": list(part.dims)}
    args = {"shapeType": _GEOM[kind]}
    if kind == "box":
        args["halfExtents"] = list(part.dims)
    elif kind == "cylinder":
        args["radius"] = part.dims[0]
        args["height" if collision else "length"] = part.dims[1]
    else:
        args["radius"] = part.dims[0]
    return args


def _frame(part: Part, collision: bool) -> tuple[list, list]:
    """Position and orientation of a part's shape in the body frame."""
    if collision and part.shape == "mesh" and part.collision_mesh is None:
        # A mesh's stand-in box is already expressed in the body frame, centred on the origin.
        return [0, 0, 0], [0, 0, 0, 1]
    return list(part.offset), list(part.orn)


def _shapes(cid: int, part: Part, with_collision: bool) -> tuple[int, int]:
    col = -1
    if with_collision and not _visual_only(part):
        pos, orn = _frame(part, True)
        col = p.createCollisionShape(**_shape_args(part, True), collisionFramePosition=pos,
                                     collisionFrameOrientation=orn, physicsClientId=cid)
    pos, orn = _frame(part, False)
    vis = p.createVisualShape(**_shape_args(part, False), rgbaColor=list(part.rgba),
                              visualFramePosition=pos, visualFrameOrientation=orn,
                              physicsClientId=cid)
    return col, vis


def create_body(cid: int, parts: list[Part], mass: float, position, orientation=(0, 0, 0, 1),
                collide: bool = True, compound: bool = False) -> int:
    """Part 0 is the base; the others hang on fixed joints so each keeps its own colour, or, with
    ``compound``, every part is a shape of one rigid body."""
    if compound:
        return _compound_body(cid, parts, mass, position, orientation, collide)
    shapes = [_shapes(cid, part, collide) for part in parts]
    total = sum(_weight(part) for part in parts)
    masses = [mass * _weight(part) / total for part in parts] if mass > 0 else [0.0] * len(parts)
    n = len(parts) - 1
    uid = p.createMultiBody(
        baseMass=masses[0], baseCollisionShapeIndex=shapes[0][0],
        baseVisualShapeIndex=shapes[0][1], basePosition=list(position),
        baseOrientation=list(orientation),
        linkMasses=masses[1:], linkCollisionShapeIndices=[s[0] for s in shapes[1:]],
        linkVisualShapeIndices=[s[1] for s in shapes[1:]],
        linkPositions=[[0, 0, 0]] * n, linkOrientations=[[0, 0, 0, 1]] * n,
        linkInertialFramePositions=[[0, 0, 0]] * n,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
        linkParentIndices=[0] * n, linkJointTypes=[p.JOINT_FIXED] * n,
        linkJointAxis=[[0, 0, 1]] * n, physicsClientId=cid)
    for link, part in enumerate(parts, -1):
        if part.texture is None:
            # Drop any texture the mesh's .mtl brings, so the colour word is what the image shows.
            p.changeVisualShape(uid, link, rgbaColor=list(part.rgba), textureUniqueId=-1,
                                physicsClientId=cid)
        elif part.texture != "mtl":  # an explicit image; "mtl" keeps the one already loaded
            tex = p.loadTexture(str(part.texture), physicsClientId=cid)
            p.changeVisualShape(uid, link, rgbaColor=list(part.rgba), textureUniqueId=tex,
                                physicsClientId=cid)
        if mass > 0:
            # Damping stops round objects rolling for seconds; the pose it ends in is the same.
            p.changeDynamics(uid, link, lateralFriction=0.8, spinningFriction=0.001,
                             rollingFriction=0.001, linearDamping=0.1, angularDamping=0.3,
                             physicsClientId=cid)
    return uid


def _compound_body(cid: int, parts: list[Part], mass: float, position, orientation,
                   collide: bool) -> int:
    solid = [part for part in parts if collide and not _visual_only(part)]
    col = -1
    if solid:
        col = p.createCollisionShapeArray(**_array_args(solid, True), physicsClientId=cid)
    vis = p.createVisualShapeArray(**_array_args(parts, False),
                                   rgbaColors=[list(part.rgba) for part in parts],
                                   physicsClientId=cid)
    # Maximal coordinates: a btRigidBody, not a one-link btMultiBody (a static one for mass 0).
    uid = p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                            basePosition=list(position), baseOrientation=list(orientation),
                            useMaximalCoordinates=True, physicsClientId=cid)
    for index, part in enumerate(parts):
        if part.texture is None and part.shape == "mesh":
            # Drop any texture the mesh's .mtl brings, so the colour word is what the image shows.
            p.changeVisualShape(uid, -1, shapeIndex=index, rgbaColor=list(part.rgba),
                                textureUniqueId=-1, physicsClientId=cid)
        elif part.texture is not None and part.texture != "mtl":
            tex = p.loadTexture(str(part.texture), physicsClientId=cid)
            p.changeVisualShape(uid, -1, shapeIndex=index, rgbaColor=list(part.rgba),
                                textureUniqueId=tex, physicsClientId=cid)
    if mass > 0:
        p.changeDynamics(uid, -1, lateralFriction=0.8, spinningFriction=0.001,
                         rollingFriction=0.001, linearDamping=0.1, angularDamping=0.3,
                         physicsClientId=cid)
    return uid


def _array_args(parts: list[Part], collision: bool) -> dict:
    """createCollisionShapeArray / createVisualShapeArray arguments: one entry per part, the
    unused fields of each filled with PyBullet's defaults."""
    where = "collision" if collision else "visual"
    out = {"shapeTypes": [], "radii": [], "halfExtents": [], "lengths": [], "fileNames": [],
           "meshScales": [], f"{where}FramePositions": [], f"{where}FrameOrientations": []}
    for part in parts:
        a = _shape_args(part, collision)
        pos, orn = _frame(part, collision)
        out["shapeTypes"].append(a["shapeType"])
        out["radii"].append(a.get("radius", 0.5))
        out["halfExtents"].append(a.get("halfExtents", [0.5, 0.5, 0.5]))
        out["lengths"].append(a.get("height", a.get("length", 1.0)))
        out["fileNames"].append(a.get("fileName", ""))
        out["meshScales"].append(a.get("meshScale", [1.0, 1.0, 1.0]))
        out[f"{where}FramePositions"].append(pos)
        out[f"{where}FrameOrientations"].append(orn)
    return out


def _visual_only(part: Part) -> bool:
    """A mesh with neither a collision mesh nor a stand-in box: the extra parts of a multi-part
    model, whose first part carries the collision box of the whole object."""
    return part.shape == "mesh" and part.collision_mesh is None and part.box is None


def _weight(part: Part) -> float:
    if _visual_only(part):
        return 1e-9  # it has no collision shape, so it carries (almost) none of the mass
    d = part.box if part.shape == "mesh" and part.box else part.dims
    if part.shape == "cylinder":
        return d[0] * d[0] * d[1] + 1e-9
    if part.shape == "sphere":
        return d[0] ** 3 + 1e-9
    if part.shape == "mesh" and not part.box:
        return 1.0
    return d[0] * d[1] * d[2] + 1e-9


def box_part(half, rgba, offset=(0.0, 0.0, 0.0)) -> Part:
    return Part("box", tuple(float(h) for h in half), tuple(rgba), tuple(float(o) for o in offset))


def textured_plane(cid: int, size, position, orientation, texture: str, rgba) -> int:
    """A visual-only plane (no collision) facing its +z, carrying a texture tile of
    scenegen/textures.py repeated every UNIT metres and tinted by ``rgba``."""
    from . import textures
    mesh = textures.plane_mesh(float(size[0]), float(size[1]), textures.UNIT[texture])
    vis = p.createVisualShape(p.GEOM_MESH, fileName=mesh, rgbaColor=list(rgba),
                              physicsClientId=cid)
    uid = p.createMultiBody(0, -1, vis, list(position), list(orientation), physicsClientId=cid)
    tex = p.loadTexture(textures.texture_path(texture), physicsClientId=cid)
    p.changeVisualShape(uid, -1, textureUniqueId=tex, physicsClientId=cid)
    return uid


def textured_body(cid: int, parts: list[Part], texture: str, position,
                  compound: bool = False) -> int:
    """A static body whose every part carries a texture of scenegen/textures.py, tinted by the
    part's colour (a box maps part of the image onto each face: fine for wood grain)."""
    from . import textures
    uid = create_body(cid, parts, 0.0, position, compound=compound)
    tex = p.loadTexture(textures.texture_path(texture), physicsClientId=cid)
    for k in range(len(parts)):
        where = {"linkIndex": -1, "shapeIndex": k} if compound else {"linkIndex": k - 1}
        p.changeVisualShape(uid, **where, textureUniqueId=tex, physicsClientId=cid)
    return uid
