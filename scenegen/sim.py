"""A PyBullet DIRECT client with the few operations scenegen needs, and the renderer choice.

Two renderers draw the images (docs/rendering.md):

- ``tiny``: PyBullet's CPU ``ER_TINY_RENDERER``; the reference, byte-identical on every machine;
- ``egl``: PyBullet's EGL plugin (``eglRenderer``), OpenGL on a GPU where the machine has one.

The EGL plugin's quirks, measured with pybullet 3.2.7 (Mesa llvmpipe; docs/rendering.md has the
table): it must be loaded into a client before any body (bodies made before it are never drawn),
unloading it and loading it again in one process crashes the process (SIGSEGV), textures loaded
after a reset show an earlier scene's image, memory grows over resets, and ``shadow=`` is
ignored.  So a ``Sim("egl")`` loads it right after connecting and never unloads it, takes a fresh
client (and plugin) for every scene, and orders its renders so that shadows are on exactly when
asked for.  Whether EGL works on a machine is found out in a child process (``probe_egl``), where
a crash costs nothing.  Once loaded, the plugin draws every ``getCameraImage`` of its client,
whatever ``renderer=`` says.
"""
from __future__ import annotations

import contextlib
import ctypes
import glob
import importlib.util
import json
import os
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
from ._pybullet import pybullet as p

from .camera import CameraSpec
from .config import RENDERERS, ConfigError

TIME_STEP = 1.0 / 240.0
CHECK_EVERY = 24  # steps between rest checks: a tenth of a simulated second

# GL_RENDERER strings of CPU (software) OpenGL: Mesa's llvmpipe / softpipe / swrast, lavapipe.
SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "software", "lavapipe")
GPU_NODES = ("/dev/nvidia[0-9]*", "/dev/dri/renderD*")  # device files of a GPU a process can use
PROBE_MARK = "SCENEGEN-EGL-PROBE "  # prefix of the probe's one result line on stdout
PROBE_TIMEOUT = 60.0  # seconds; a probe that hangs counts as EGL unavailable
# With EGL each scene gets a fresh client.  After a reset the plugin draws textures loaded
# since then with the wrong image (an earlier scene's), and keeps what every reset dropped
# (measured: ~9 MB a 640x480 scene, 524 -> 1532 MB over 120 scenes); a fresh client does neither.
EGL_SCENES_PER_CLIENT = 1


class EglUnavailable(RuntimeError):
    """The EGL plugin is missing or did not load into the client."""


class Sim:
    def __init__(self, renderer: str = "tiny") -> None:
        if renderer not in ("tiny", "egl"):
            raise ValueError(f"a Sim renders with 'tiny' or 'egl', got {renderer!r}")
        self.renderer = renderer
        self.resets = 0  # resets of the current client
        self.renders = 0  # renders by the current client
        self.cid = self._connect()

    def _connect(self) -> int:
        cid = p.connect(p.DIRECT)
        if self.renderer == "egl":
            try:
                load_egl_plugin(cid)  # before any body: bodies made earlier are never drawn
            except BaseException:
                p.disconnect(physicsClientId=cid)
                raise
        return cid

    def reset(self) -> None:
        if self.renderer == "egl" and self.resets >= EGL_SCENES_PER_CLIENT:
            self.close()  # frees what the plugin kept; a scene never depends on the client
            self.cid, self.resets, self.renders = self._connect(), 0, 0
        self.resets += 1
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
        args = dict(shadow=int(shadows),
                    lightDirection=light["direction"], lightColor=light["color"],
                    lightDistance=light["distance"], lightAmbientCoeff=light["ambient"],
                    lightDiffuseCoeff=light["diffuse"], lightSpecularCoeff=light["specular"],
                    physicsClientId=self.cid)
        if self.renderer == "egl":
            # The plugin ignores ``shadow``: a client's first two renders have no shadows and
            # later ones draw them from the light of an earlier call.  So without shadows a scene
            # takes one of a fresh client's first two renders, and with them two small renders
            # of the same view first (then the image equals the one every later call gives).
            if not shadows and self.renders >= 2:
                raise RuntimeError("EGL draws shadows from a client's third render on; reset() "
                                   "before rendering a scene without shadows again")
            with quiet_stdio():  # the plugin prints its GL vendor on some calls
                for _ in range(2 if shadows and self.renders < 2 else 0):
                    p.getCameraImage(32, 24, view, proj, renderer=p.ER_BULLET_HARDWARE_OPENGL,
                                     **args)
                    self.renders += 1
                w, h, rgba, _depth, seg = p.getCameraImage(
                    camera.width, camera.height, view, proj,
                    renderer=p.ER_BULLET_HARDWARE_OPENGL, **args)
                self.renders += 1
        else:
            w, h, rgba, _depth, seg = p.getCameraImage(
                camera.width, camera.height, view, proj, renderer=p.ER_TINY_RENDERER, **args)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
        return np.ascontiguousarray(rgb), np.asarray(seg, dtype=np.int32).reshape(h, w)

    def close(self) -> None:
        with quiet_stdio() if self.renderer == "egl" else contextlib.nullcontext():
            try:
                p.disconnect(physicsClientId=self.cid)
            except p.error:
                pass


# --------------------------------------------------------------------------- EGL

def egl_plugin_path() -> str | None:
    """The EGL renderer plugin that ships in the pybullet wheel, or None."""
    spec = importlib.util.find_spec("eglRenderer")
    return spec.origin if spec is not None and spec.origin else None


@contextlib.contextmanager
def quiet_stdio():
    """fd 1 and 2 to /dev/null while the plugin's C code talks (it prints on both)."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = (os.dup(1), os.dup(2))
    except (OSError, ValueError, AttributeError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        _flush_c_stdio()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def load_egl_plugin(cid: int, quiet: bool = True) -> int:
    """Load the EGL plugin into client ``cid`` (which must hold no body yet); its plugin id."""
    path = egl_plugin_path()
    if path is None:
        raise EglUnavailable("this pybullet has no eglRenderer plugin")
    with quiet_stdio() if quiet else contextlib.nullcontext():
        pid = p.loadPlugin(path, "_eglRendererPlugin", physicsClientId=cid)
    if pid < 0:
        raise EglUnavailable("the eglRenderer plugin did not load (no usable EGL display)")
    return pid


def gpu_device_nodes() -> list[str]:
    """Device files of GPUs this process could open (NVIDIA, or any DRM render node)."""
    return sorted(f for pattern in GPU_NODES for f in glob.glob(pattern))


@dataclass(frozen=True)
class EglProbe:
    """What a child process found when it loaded the plugin and rendered the check scene."""

    loaded: bool  # the plugin loaded into a client
    renders: bool  # ... and drew the check scene as TinyRenderer does (same bodies, same places)
    gl_renderer: str | None  # the GL_RENDERER string the plugin printed
    why: str  # one line: what worked or what went wrong

    @property
    def software(self) -> bool:
        return self.gl_renderer is None or any(s in self.gl_renderer.lower()
                                               for s in SOFTWARE_GL)

    @property
    def gpu(self) -> bool:
        return self.loaded and self.renders and not self.software


def probe_egl(timeout: float = PROBE_TIMEOUT) -> EglProbe:
    """Load the EGL plugin and render a check scene in a child process (a crash there is safe)."""
    if egl_plugin_path() is None:
        return EglProbe(False, False, None, "this pybullet has no eglRenderer plugin")
    code = "from scenegen.sim import _probe_child; _probe_child()"
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=timeout, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    except subprocess.TimeoutExpired:
        return EglProbe(False, False, None, f"the EGL check did not finish in {timeout:.0f} s")
    gl = next((line.split("=", 1)[1].strip() for line in r.stdout.splitlines()
               if line.startswith("GL_RENDERER=")), None)
    result = next((json.loads(line[len(PROBE_MARK):]) for line in r.stdout.splitlines()
                   if line.startswith(PROBE_MARK)), None)
    if result is None:
        how = f"signal {-r.returncode}" if r.returncode < 0 else f"exit status {r.returncode}"
        return EglProbe(False, False, gl, f"the EGL check crashed ({how})")
    return EglProbe(result["loaded"], result["renders"], gl, result["why"])


def _check_scene(cid: int) -> None:
    """A floor, four coloured shapes and a tinted textured plane (as world v2's floors)."""
    from . import textures
    p.resetSimulation(physicsClientId=cid)
    shapes = [(p.GEOM_BOX, {"halfExtents": [0.6, 0.45, 0.01]}, (0.55, 0.5, 0.45), (0, 0, -0.01)),
              (p.GEOM_BOX, {"halfExtents": [0.08, 0.08, 0.08]}, (0.9, 0.1, 0.1), (-0.2, 0.1, 0.08)),
              (p.GEOM_SPHERE, {"radius": 0.09}, (0.1, 0.7, 0.2), (0.2, 0.12, 0.09)),
              (p.GEOM_CYLINDER, {"radius": 0.07, "length": 0.2}, (0.1, 0.2, 0.9), (-0.15, -0.15, 0.1)),
              (p.GEOM_BOX, {"halfExtents": [0.12, 0.05, 0.04]}, (0.95, 0.85, 0.1), (0.2, -0.15, 0.04))]
    for geom, dims, rgb, pos in shapes:
        vis = p.createVisualShape(geom, rgbaColor=[*rgb, 1.0], physicsClientId=cid, **dims)
        p.createMultiBody(0, -1, vis, list(pos), physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_MESH, fileName=textures.plane_mesh(0.3, 0.2, 0.6),
                              rgbaColor=[0.9, 0.6, 0.5, 1.0], physicsClientId=cid)
    uid = p.createMultiBody(0, -1, vis, [0.0, 0.3, 0.002], physicsClientId=cid)
    tex = p.loadTexture(textures.texture_path("tiles"), physicsClientId=cid)
    p.changeVisualShape(uid, -1, textureUniqueId=tex, physicsClientId=cid)


def _check_render(cid: int, renderer: int):
    cam = CameraSpec((0.0, -0.3, 1.3), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 45.0, 128, 96)
    view, proj = cam.gl_matrices()
    _w, _h, rgba, _d, seg = p.getCameraImage(
        cam.width, cam.height, view, proj, lightDirection=[0.3, -0.4, 0.85],
        renderer=renderer, physicsClientId=cid)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[:, :, :3]
    return rgb.astype(np.int16), np.asarray(seg, dtype=np.int64).reshape(cam.height, cam.width)


def compare_check_renders(rgb_e, seg_e, rgb_t, seg_t) -> tuple[bool, str]:
    """Does the EGL render show what TinyRenderer shows (same bodies, same pixels, like colours)?"""
    ids_t = set(np.unique(seg_t).tolist()) - {-1}
    ids_e = set(np.unique(seg_e).tolist()) - {-1}
    if ids_e != ids_t:
        return False, (f"the EGL check scene shows bodies {sorted(ids_e)}, TinyRenderer "
                       f"{sorted(ids_t)}")
    agree = float((seg_e == seg_t).mean())
    if agree < 0.95:
        return False, f"the EGL check scene's pixels agree with TinyRenderer's on {agree:.1%} only"
    same = (seg_e == seg_t) & (seg_t >= 0)  # the background's clear colour differs by design
    diff = float(np.abs(rgb_e - rgb_t)[same].mean())
    if diff > 40:
        return False, f"the EGL check scene's colours differ from TinyRenderer's by {diff:.0f} levels"
    return True, f"the EGL check scene matches TinyRenderer ({agree:.1%} of pixels, colours " \
                 f"within {diff:.0f} levels)"


def _probe_child() -> None:
    """Run in a child process by ``probe_egl``: one JSON line on stdout, after the plugin's own."""
    def say(loaded: bool, renders: bool, why: str) -> None:
        _flush_c_stdio()
        print(PROBE_MARK + json.dumps({"loaded": loaded, "renders": renders, "why": why}),
              flush=True)

    tiny = p.connect(p.DIRECT)
    egl = p.connect(p.DIRECT)
    try:
        load_egl_plugin(egl, quiet=False)  # its GL_RENDERER line is what the parent reads
    except EglUnavailable as e:
        say(False, False, str(e))
        return
    _flush_c_stdio()
    _check_scene(tiny)
    _check_scene(egl)
    rgb_t, seg_t = _check_render(tiny, p.ER_TINY_RENDERER)
    rgb_e, seg_e = _check_render(egl, p.ER_BULLET_HARDWARE_OPENGL)
    ok, why = compare_check_renders(rgb_e, seg_e, rgb_t, seg_t)
    say(True, ok, why)


# --------------------------------------------------------------------------- the choice

@dataclass(frozen=True)
class RenderChoice:
    """The renderer a run uses, and why; stored as the manifest's ``render``."""

    renderer: str  # "tiny" or "egl": what draws the images
    requested: str  # the `renderer` setting: auto, tiny or egl
    why: str  # one line
    gl_renderer: str | None = None  # the OpenGL renderer string when the plugin was tried

    def to_record(self) -> dict:
        return {"renderer": self.renderer, "requested": self.requested,
                "gl_renderer": self.gl_renderer, "why": self.why}

    def line(self) -> str:
        name = {"tiny": "TinyRenderer (CPU)", "egl": "EGL"}[self.renderer]
        return f"renderer {self.renderer}: {name}; {self.why}"


class RendererUnavailable(ConfigError):
    """``renderer = "egl"`` on a machine where EGL does not render on a GPU (exit status 2)."""


def choose_renderer(requested: str, world: str = "v2", probe=probe_egl) -> RenderChoice:
    """Resolve the `renderer` setting on this machine.

    ``auto`` takes EGL only where a GPU device file exists and the plugin, in a child process,
    loads, reports a hardware GL renderer and draws the check scene as TinyRenderer does; in world
    v1 (whose point is reproducing earlier datasets byte for byte) it always takes TinyRenderer.
    ``egl`` takes EGL under the same conditions and raises ``RendererUnavailable`` otherwise.
    """
    if requested == "tiny":
        return RenderChoice("tiny", "tiny", "asked for")
    if requested not in RENDERERS:
        raise ValueError(f"renderer must be one of {', '.join(RENDERERS)}, got {requested!r}")
    if requested == "auto" and world == "v1":
        return RenderChoice("tiny", "auto", "world v1 renders with the reference renderer")
    nodes = gpu_device_nodes()
    if requested == "auto" and not nodes:
        return RenderChoice("tiny", "auto", "no GPU device found (no /dev/nvidia*, no "
                            "/dev/dri/renderD*)")
    found = probe()
    if found.gpu:
        return RenderChoice("egl", requested, f"EGL renders on {found.gl_renderer}",
                            found.gl_renderer)
    if not found.loaded or not found.renders:
        why = found.why
    else:
        why = f"EGL renders on {found.gl_renderer or 'an unnamed GL renderer'}, in software, " \
              f"not on a GPU"
    if not nodes:
        why = f"no GPU device found; {why}"
    if requested == "egl":
        raise RendererUnavailable(f"renderer egl is not available on this machine: {why}; use "
                                  f"--renderer tiny or auto")
    return RenderChoice("tiny", "auto", why, found.gl_renderer)
