"""A PyBullet DIRECT client with the few operations scenegen needs, TinyRenderer only."""
from __future__ import annotations

import numpy as np
from ._pybullet import pybullet as p

from .camera import CameraSpec

TIME_STEP = 1.0 / 240.0
CHECK_EVERY = 24  # steps between rest checks: a tenth of a simulated second


class Sim:
    def __init__(self) -> None:
        self.cid = p.connect(p.DIRECT)

    def reset(self) -> None:
        p.resetSimulation(physicsClientId=self.cid)
        p.setGravity(0, 0, -9.81, physicsClientId=self.cid)
        p.setTimeStep(TIME_STEP, physicsClientId=self.cid)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=self.cid)

    def settle(self, uids: list[int], max_steps: int, speed: float) -> tuple[int, bool]:
        """Step until every body moves slower than ``speed`` (m/s, and rad/s x 5 cm), capped."""
        steps = 0
        while steps < max_steps:
            n = min(CHECK_EVERY, max_steps - steps)
            for _ in range(n):
                p.stepSimulation(physicsClientId=self.cid)
            steps += n
            if self._at_rest(uids, speed):
                return steps, True
        return steps, self._at_rest(uids, speed)

    def _at_rest(self, uids: list[int], speed: float) -> bool:
        for uid in uids:
            lin, ang = p.getBaseVelocity(uid, physicsClientId=self.cid)
            if (lin[0] ** 2 + lin[1] ** 2 + lin[2] ** 2) > speed ** 2:
                return False
            if 0.0025 * (ang[0] ** 2 + ang[1] ** 2 + ang[2] ** 2) > speed ** 2:
                return False
        return True

    def pose(self, uid: int):
        return p.getBasePositionAndOrientation(uid, physicsClientId=self.cid)

    def remove(self, uid: int) -> None:
        p.removeBody(uid, physicsClientId=self.cid)

    def render(self, camera: CameraSpec, light: dict, shadows: bool = False):
        """RGB (H, W, 3) uint8 and the raw segmentation buffer (H, W) int32."""
        view, proj = camera.gl_matrices()
        w, h, rgba, _depth, seg = p.getCameraImage(
            camera.width, camera.height, view, proj, shadow=int(shadows),
            lightDirection=light["direction"], lightColor=light["color"],
            lightDistance=light["distance"], lightAmbientCoeff=light["ambient"],
            lightDiffuseCoeff=light["diffuse"], lightSpecularCoeff=light["specular"],
            renderer=p.ER_TINY_RENDERER, physicsClientId=self.cid)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
        return np.ascontiguousarray(rgb), np.asarray(seg, dtype=np.int32).reshape(h, w)

    def close(self) -> None:
        try:
            p.disconnect(physicsClientId=self.cid)
        except p.error:
            pass
