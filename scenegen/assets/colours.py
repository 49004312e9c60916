"""Colour names of an object from its rendered pixels, and the committed table of them.

    python -m scenegen.assets.colours --write   # recompute colours.json for every model
    python -m scenegen.assets.colours --check   # recompute and compare with colours.json

**Rendering.** The object alone, at the origin, seen by TinyRenderer at 128 x 128 from five
fixed views (four sides 35 degrees above the horizon, 90 degrees apart, and straight down) under
white ambient light only (ambient 1, diffuse 0, specular 0): a pixel shows the surface's own
colour (its texture times its RGBA), with no shading to darken a side.  The pixels are those of
its segmentation mask, over all five views.

**Dominant colours.** The pixels (every n-th, at most 20,000) go to CIELAB (sRGB, D65) and are
clustered by k-means (k = 8, 12 rounds) started from a fixed, data-only seeding: the pixel
nearest the mean, then repeatedly the pixel farthest from the chosen ones.  Each cluster centre
gets a palette name by the rule below; the names' shares are the summed cluster sizes.  An
object's colours are the names holding at least ``MIN_SHARE`` (20 %) of its pixels, by share,
at most three; the first is its colour.  So a two-tone mug (white and yellow) carries both.

**The rule** (``name_of``), on L* (lightness), C* (chroma) and h (hue angle, degrees):

1. achromatic when C* < 11 + L*/10 (a light grey may show more tint than a dark one: world v1's
   jitter gives its white and grey up to C* = 15), or when L* < 15 and C* < 25: black if
   L* < 30, white if L* > 80, grey otherwise;
2. brown when the hue is orange to yellow (38 <= h < 100) and either dark (L* < 55 and
   C* < 50) or pale and dull (L* < 82 and C* < 30): brown is dark orange or dark yellow, and
   tan; and when a dull dark red (20 <= h < 38, L* < 45, C* < 25: mahogany), where a
   brighter dark red stays red;
3. pink when light and red-to-magenta: L* >= 60 with h >= 325 or h < 30, or L* >= 72 with
   30 <= h < 50;
4. otherwise the hue sector: red [345, 50), orange [50, 75), yellow [75, 115), green [115, 200),
   blue [200, 303), purple [303, 345), except that a very saturated blue (C* > 100) stays blue
   up to h = 308: pure sRGB blue has h = 306 and C* = 134, lavender h = 307 and C* = 36.

The palette's own colours (scenegen.catalogue.PALETTE), with world v1's jitter, fall inside
their own names, so a procedural object gets back the colour it was built with
(tests/test_assets_colours.py checks both).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .._pybullet import pybullet as p
from ..bodies import create_body

TABLE = Path(__file__).with_name("colours.json")
MIN_SHARE = 0.2
MAX_COLOURS = 3
SIZE = 128
K = 8
ROUNDS = 12
MAX_PIXELS = 20000
VIEWS = ((45, 35), (135, 35), (225, 35), (315, 35), (0, 89.9))  # (azimuth, elevation) degrees


def srgb_to_lab(rgb) -> np.ndarray:
    """sRGB in [0, 1], shape (..., 3) -> CIELAB (D65), shape (..., 3)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]),
                     200 * (f[..., 1] - f[..., 2])], axis=-1)


_SECTORS = ((50, "red"), (75, "orange"), (115, "yellow"), (200, "green"), (303, "blue"),
            (345, "purple"), (360, "red"))


def name_of(lab) -> str:
    """The palette name of one CIELAB colour (the rule in the module docstring)."""
    lightness, a, b = (float(v) for v in lab)
    chroma = float(np.hypot(a, b))
    hue = float(np.degrees(np.arctan2(b, a)) % 360)
    if chroma < 11 + lightness / 10 or (lightness < 15 and chroma < 25):
        return "black" if lightness < 30 else "white" if lightness > 80 else "grey"
    if 38 <= hue < 100 and ((lightness < 55 and chroma < 50) or (lightness < 82 and chroma < 30)):
        return "brown"
    if 20 <= hue < 38 and lightness < 45 and chroma < 25:
        return "brown"
    if (lightness >= 60 and (hue >= 325 or hue < 30)) or (lightness >= 72 and 30 <= hue < 50):
        return "pink"
    if chroma > 100 and 303 <= hue < 308:
        return "blue"
    return next(name for bound, name in _SECTORS if hue < bound)


_UNIT = np.random.default_rng(0).uniform(-1.0, 1.0, (240, 3))  # fixed: sampling draws none


def _surface_samples(part) -> tuple[np.ndarray, float]:
    """Points spread over a primitive part's surface, in the body frame, and its area (m^2)."""
    from ..catalogue import _rotate
    u = _UNIT
    d = part.box if part.shape == "mesh" and part.box else part.dims
    if part.shape == "sphere":
        pts, area = u / np.linalg.norm(u, axis=1, keepdims=True) * d[0], 4 * np.pi * d[0] ** 2
    elif part.shape == "cylinder":
        r, length = d
        ang = np.pi * u[:, 0]
        side = u[:, 1] > -0.3  # about the side's share of a squat cylinder's area
        rad = np.where(side, r, r * np.sqrt(np.abs(u[:, 2])))
        z = np.where(side, u[:, 2] * length / 2, np.sign(u[:, 2]) * length / 2)
        pts, area = np.c_[rad * np.cos(ang), rad * np.sin(ang), z], 2 * np.pi * r * (r + length)
    else:
        half = np.array(d[:3])
        face = np.argmax(np.abs(u), axis=1)  # push each point onto the face it is nearest
        pts = u.copy()
        pts[np.arange(len(u)), face] = np.sign(u[np.arange(len(u)), face])
        pts, area = pts * half, 8 * (half[0] * half[1] + half[1] * half[2] + half[0] * half[2])
    if part.shape == "mesh":
        return pts, area  # a mesh's box is already in the body frame
    return _rotate(pts, part.orn) + np.array(part.offset), area


def _inside(points: np.ndarray, part) -> np.ndarray:
    """Which body-frame points lie strictly inside a primitive part."""
    from ..catalogue import _rotate
    d = part.box if part.shape == "mesh" and part.box else part.dims
    if part.shape != "mesh":
        inv = (-part.orn[0], -part.orn[1], -part.orn[2], part.orn[3])
        points = _rotate(points - np.array(part.offset), inv)
    shrink = 0.999
    if part.shape == "sphere":
        return np.linalg.norm(points, axis=1) < d[0] * shrink
    if part.shape == "cylinder":
        return (np.hypot(points[:, 0], points[:, 1]) < d[0] * shrink) & \
            (np.abs(points[:, 2]) < d[1] / 2 * shrink)
    return np.all(np.abs(points) < np.array(d[:3]) * shrink, axis=1)


def part_colours(parts, colour: str) -> tuple[str, ...]:
    """The colours of a procedural object without rendering it: ``colour`` (the one it was built
    with) first, then every other name whose parts hold at least MIN_SHARE of the surface.

    The rule is the one used on pixels, applied to each part's RGB, with the part's surface
    area outside every other part standing in for visible pixels (the pages inside a book's
    cover do not count); tests/test_assets_colours.py renders builders and compares.
    """
    area: dict[str, float] = {}
    for i, part in enumerate(parts):
        if part.shape == "mesh" and not part.box:
            continue
        pts, a = _surface_samples(part)
        hidden = np.zeros(len(pts), dtype=bool)
        for j, other in enumerate(parts):
            if j != i and not (other.shape == "mesh" and not other.box):
                hidden |= _inside(pts, other)
        name = name_of(srgb_to_lab(np.array(part.rgba[:3])))
        area[name] = area.get(name, 0.0) + a * float(1 - hidden.mean())
    total = sum(area.values()) or 1.0
    others = sorted((n for n in area if n != colour and area[n] / total >= MIN_SHARE),
                    key=lambda n: -area[n])
    return (colour, *others[:MAX_COLOURS - 1])


def _seeds(lab: np.ndarray, k: int) -> np.ndarray:
    """Farthest-point seeding from the pixel nearest the mean: deterministic, data only."""
    first = int(np.argmin(((lab - lab.mean(0)) ** 2).sum(1)))
    chosen = [first]
    dist = ((lab - lab[first]) ** 2).sum(1)
    for _ in range(1, k):
        nxt = int(np.argmax(dist))
        if dist[nxt] == 0:
            break
        chosen.append(nxt)
        dist = np.minimum(dist, ((lab - lab[nxt]) ** 2).sum(1))
    return lab[chosen].copy()


def dominant_colours(rgb_pixels: np.ndarray) -> list[tuple[str, float]]:
    """(name, share) for every palette name among the clusters of (N, 3) uint8 pixels, by share."""
    px = np.asarray(rgb_pixels, dtype=np.float64).reshape(-1, 3) / 255.0
    if len(px) == 0:
        return []
    px = px[:: max(1, len(px) // MAX_PIXELS)]
    lab = srgb_to_lab(px)
    centres = _seeds(lab, K)
    for _ in range(ROUNDS):
        label = np.argmin(((lab[:, None, :] - centres[None]) ** 2).sum(2), axis=1)
        centres = np.array([lab[label == j].mean(0) if (label == j).any() else centres[j]
                            for j in range(len(centres))])
    label = np.argmin(((lab[:, None, :] - centres[None]) ** 2).sum(2), axis=1)
    shares: dict[str, float] = {}
    for j, centre in enumerate(centres):
        n = int((label == j).sum())
        if n:
            name = name_of(centre)
            shares[name] = shares.get(name, 0.0) + n / len(lab)
    return sorted(((n, round(s, 4)) for n, s in shares.items()), key=lambda t: (-t[1], t[0]))


def colour_names(shares: list[tuple[str, float]]) -> list[str]:
    """The names an object carries: share >= MIN_SHARE, at most MAX_COLOURS, at least one."""
    names = [n for n, s in shares if s >= MIN_SHARE][:MAX_COLOURS]
    return names or [shares[0][0]]


def render_pixels(cid: int, parts, extent) -> np.ndarray:
    """(N, 3) uint8 pixels of the object's mask over the five fixed views, ambient light only."""
    uid = create_body(cid, parts, 0.0, (0.0, 0.0, 0.0), collide=False)
    radius = 0.5 * float(np.linalg.norm(extent))
    out = []
    proj = p.computeProjectionMatrixFOV(30, 1.0, radius * 0.2, radius * 12)
    for az, el in VIEWS:
        a, e = np.radians(az), np.radians(el)
        eye = radius * 4.2 * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        view = p.computeViewMatrix(eye.tolist(), [0, 0, 0], [0, 0, 1] if el < 89 else [0, 1, 0])
        _, _, rgba, _, seg = p.getCameraImage(
            SIZE, SIZE, view, proj, lightDirection=[0.3, 0.2, 1.0], lightColor=[1, 1, 1],
            lightAmbientCoeff=1.0, lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0, shadow=0,
            renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
        img = np.asarray(rgba, dtype=np.uint8).reshape(SIZE, SIZE, 4)[:, :, :3]
        mask = (np.asarray(seg, dtype=np.int64).reshape(SIZE, SIZE) & 0xFFFFFF) == uid
        out.append(img[mask])
    p.removeBody(uid, physicsClientId=cid)
    return np.concatenate(out)


def model_colours(cid: int, model_id: str) -> dict:
    """{"colors": [...], "shares": [[name, share], ...]} of one mesh model, rendered alone."""
    from .catalogue import mesh_parts
    from .library import available
    model = next(m for m in available() if m.id == model_id)
    length = model.native_length if model.native_length < 1.0 else 0.1
    shares = dominant_colours(render_pixels(cid, mesh_parts(model, length), model.extent))
    return {"colors": colour_names(shares), "shares": [[n, s] for n, s in shares]}


def compute(model_ids=None) -> dict:
    from .library import available
    cid = p.connect(p.DIRECT)
    try:
        # A tinted mesh carries the colour it is drawn in, as a builder does: nothing to compute.
        ids = model_ids or [m.id for m in available() if not m.tint]
        return {mid: model_colours(cid, mid) for mid in ids}
    finally:
        p.disconnect(physicsClientId=cid)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenegen.assets.colours",
                                 description="recompute the colour names of the mesh models")
    ap.add_argument("--write", action="store_true", help="rewrite colours.json")
    ap.add_argument("--check", action="store_true", help="compare with colours.json")
    args = ap.parse_args(argv)
    table = compute()
    if args.check:
        old = json.loads(TABLE.read_text(encoding="utf-8"))["models"]
        bad = [m for m in table if old.get(m) != table[m]]
        print("colours.json is up to date" if not bad else f"colours.json differs for {bad}")
        return 1 if bad else 0
    for mid, row in table.items():
        print(f"{mid:55s} {'+'.join(row['colors']):22s} {row['shares']}")
    if args.write:
        TABLE.write_text(json.dumps({"generated_by": "python -m scenegen.assets.colours --write",
                                     "rule": "see scenegen/assets/colours.py",
                                     "models": table}, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {TABLE} ({len(table)} models)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
