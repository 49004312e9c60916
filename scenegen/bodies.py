"""Build PyBullet bodies from catalogue parts: one multibody per object, a fixed link per part."""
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


def _shapes(cid: int, part: Part, with_collision: bool) -> tuple[int, int]:
    frame = {"Position": list(part.offset), "Orientation": list(part.orn)}
    col = -1
    if with_collision and not _visual_only(part):
        # A mesh's stand-in box is already expressed in the body frame, centred on the origin.
        boxed = part.shape == "mesh" and part.collision_mesh is None
        col = p.createCollisionShape(**_shape_args(part, True),
                                     collisionFramePosition=[0, 0, 0] if boxed else frame["Position"],
                                     collisionFrameOrientation=[0, 0, 0, 1] if boxed
                                     else frame["Orientation"], physicsClientId=cid)
    vis = p.createVisualShape(**_shape_args(part, False), rgbaColor=list(part.rgba),
                              visualFramePosition=frame["Position"],
                              visualFrameOrientation=frame["Orientation"], physicsClientId=cid)
    return col, vis


def create_body(cid: int, parts: list[Part], mass: float, position, orientation=(0, 0, 0, 1),
                collide: bool = True) -> int:
    """Part 0 is the base; the others hang on fixed joints so each keeps its own colour."""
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


def textured_body(cid: int, parts: list[Part], texture: str, position) -> int:
    """A static body whose every part carries a texture of scenegen/textures.py, tinted by the
    part's colour (a box maps part of the image onto each face: fine for wood grain)."""
    from . import textures
    uid = create_body(cid, parts, 0.0, position)
    tex = p.loadTexture(textures.texture_path(texture), physicsClientId=cid)
    for link in range(-1, len(parts) - 1):
        p.changeVisualShape(uid, link, textureUniqueId=tex, physicsClientId=cid)
    return uid
