"""A contact sheet of the catalogue: every mesh model and one instance of every builder.

    python -m scenegen.assets.sheet --out docs/img/catalogue.png

Each tile is the object alone at its category's middle length, seen from 35 degrees above the
horizon under a fixed light, labelled with its model and the colours it carries.  Builders and
tinted meshes are drawn in their first colour.  Deterministic: the same installed packages give the same picture.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .._pybullet import pybullet as p
from ..bodies import create_body
from ..catalogue import _corner_points, _finish, _rgba, size_class
from .catalogue import colour_table, mesh_parts, world_categories
from .colours import part_colours

TILE = 150


def _label(model) -> str:
    if model.mesh is None:
        return model.id.split(":", 1)[1]
    return model.id.split("/")[-1].replace("+texture", " (tex)")


def _parts(cat, model, rng):
    length = float(np.mean(cat.length))
    if model.tinted:
        colour = model.colours[0]
        return mesh_parts(model.mesh, length, _rgba(rng, colour)), (colour,)
    if model.mesh is not None:
        return mesh_parts(model.mesh, length), tuple(colour_table()[model.id]["colors"])
    colour = model.colours[0]
    asset, parts = model.build(cat, rng, length, colour, _rgba(rng, colour))
    spec = _finish(cat, colour, size_class(cat, length), asset, parts, rng)
    return spec.parts, part_colours(spec.parts, colour)


def render_tile(cid, parts) -> np.ndarray:
    uid = create_body(cid, parts, 0.0, (0.0, 0.0, 0.0), collide=False)
    corners = np.concatenate([_corner_points(part) for part in parts])
    lo, hi = corners.min(0), corners.max(0)
    centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
    eye = centre + radius * 3.6 * np.array([0.55, -0.65, 0.52])
    view = p.computeViewMatrix(eye.tolist(), centre.tolist(), [0, 0, 1])
    proj = p.computeProjectionMatrixFOV(32, 1.0, radius * 0.2, radius * 10)
    _, _, rgba, _, _ = p.getCameraImage(TILE, TILE, view, proj, lightDirection=[0.4, -0.6, 1.0],
                                        lightAmbientCoeff=0.6, lightDiffuseCoeff=0.45,
                                        lightSpecularCoeff=0.05, renderer=p.ER_TINY_RENDERER,
                                        physicsClientId=cid)
    p.removeBody(uid, physicsClientId=cid)
    return np.asarray(rgba, dtype=np.uint8).reshape(TILE, TILE, 4)[:, :, :3]


def make_sheet(out: Path, cols: int = 12, only_meshes: bool = False) -> int:
    from PIL import Image, ImageDraw
    cid = p.connect(p.DIRECT)
    tiles = []
    try:
        for cat in world_categories().values():
            for model in cat.models:
                if only_meshes and model.mesh is None:
                    continue
                parts, colours = _parts(cat, model, np.random.default_rng(0))
                im = Image.fromarray(render_tile(cid, parts))
                draw = ImageDraw.Draw(im)
                draw.text((3, 2), _label(model)[:24], fill=(0, 0, 0))
                draw.text((3, TILE - 12), "+".join(colours), fill=(40, 40, 160))
                tiles.append(im)
    finally:
        p.disconnect(physicsClientId=cid)
    rows = (len(tiles) + cols - 1) // cols
    sheet = Image.new("RGB", (cols * TILE, rows * TILE), "white")
    for i, tile in enumerate(tiles):
        sheet.paste(tile, ((i % cols) * TILE, (i // cols) * TILE))
    out.parent.mkdir(parents=True, exist_ok=True)
    # 256 colours keep the picture under 600 KB; the tiles are flat-lit renders, so little shows.
    sheet.convert("P", palette=Image.Palette.ADAPTIVE, colors=256).save(out, optimize=True)
    return len(tiles)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenegen.assets.sheet", description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/img/catalogue.png"))
    ap.add_argument("--cols", type=int, default=12)
    ap.add_argument("--meshes", action="store_true", help="mesh models only")
    args = ap.parse_args(argv)
    n = make_sheet(args.out, args.cols, args.meshes)
    print(f"wrote {args.out} ({n} tiles)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
