"""Camera specs as data, and the pure projection math that matches PyBullet's OpenGL matrices."""
from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class CameraSpec:
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float  # vertical field of view, degrees
    width: int
    height: int
    near: float = 0.05
    far: float = 8.0  # also keeps far-away helper bodies out of every render

    @functools.cached_property
    def _view(self) -> np.ndarray:
        eye, target, up = (np.asarray(v, dtype=np.float64) for v in (self.eye, self.target, self.up))
        f = target - eye
        f /= np.linalg.norm(f)
        s = np.cross(f, up)
        s /= np.linalg.norm(s)
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    def view(self) -> np.ndarray:
        """World -> camera (4, 4), OpenGL lookAt (computed once per camera)."""
        return self._view

    def projection(self) -> np.ndarray:
        """Camera -> clip (4, 4), OpenGL perspective (computed once per camera)."""
        return self._projection

    @functools.cached_property
    def _projection(self) -> np.ndarray:
        f = 1.0 / math.tan(math.radians(self.fov) / 2)
        n, fa = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = f / (self.width / self.height)
        m[1, 1] = f
        m[2, 2] = (fa + n) / (n - fa)
        m[2, 3] = 2 * fa * n / (n - fa)
        m[3, 2] = -1.0
        return m

    def gl_matrices(self) -> tuple[list[float], list[float]]:
        """Column-major 16-float lists, as PyBullet takes and the scene record stores them."""
        return ([float(x) for x in self.view().T.reshape(-1)],
                [float(x) for x in self.projection().T.reshape(-1)])

    def to_record(self) -> dict:
        view, proj = self.gl_matrices()
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        d.update(view=[round(x, 7) for x in view], projection=[round(x, 7) for x in proj])
        return d


def project(points: np.ndarray, camera: CameraSpec) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) -> pixel coordinates (N, 2) and camera depth (N,), origin top-left."""
    homo = np.c_[points, np.ones(len(points))]  # (N, 4)
    cam = homo @ camera.view().T  # (N, 4) camera frame
    clip = cam @ camera.projection().T  # (N, 4) clip space
    ndc = clip[:, :3] / clip[:, 3:4]  # (N, 3)
    px = (ndc[:, 0] + 1.0) / 2.0 * camera.width
    py = (1.0 - ndc[:, 1]) / 2.0 * camera.height
    return np.stack([px, py], axis=1), -cam[:, 2]
