"""How close generated boxes scenes look to PFN-PIC: colour and brightness statistics side by side.

    python benchmarks/pfnpic_look.py REFERENCE.png                 # 12 boxes scenes of v1 and of v2
    python benchmarks/pfnpic_look.py REFERENCE.png --scenes 24 --out look.txt
    python benchmarks/pfnpic_look.py REFERENCE.png --camera-noise 2 --blur 0.7   # with camera effects

REFERENCE is an image of the PFN-PIC release (for instance its example annotation image, which is
not in this repository).  Its annotation overlay (the magenta box and arrow drawn on the photo) is
left out: pixels near pure magenta and their neighbours.  Scenes are built in this process with
TinyRenderer at 640x480, from seed 0, with the given world's defaults.

Statistics of each image (8-bit values; averages over the generated images):

- mean and sd of R, G, B; of luminance (Rec. 709 weights on the stored values); of saturation
  (HSV: (max - min) / max, in [0, 1]);
- the share of dark (luminance < 60) and bright (> 170) pixels, and the mean colour of each: in
  PFN-PIC the dark pixels are the carpet and the bright ones the paper liners and the box walls;
- a noise estimate (Immerkaer 1996: the mean absolute response to a 3x3 Laplacian-difference
  kernel, in 8-bit levels; edges count too, so a noiseless render does not read 0);
- the Hellinger distance between the image's colour histogram (8 bins a channel) and the
  reference's: 0 for the same colour distribution, 1 for disjoint ones.

For generated scenes the records also say which pixels are objects (the mask), the floor (outside
every box) and the boxes, so those regions' mean colours are given too.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image

BINS = 8  # colour histogram bins a channel
DARK, BRIGHT = 60, 170  # luminance thresholds of the dark and bright classes
LUMA = np.array([0.2126, 0.7152, 0.0722])


def load_reference(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """RGB (H, W, 3) uint8 and the mask of pixels to use (the annotation overlay left out)."""
    rgb = np.asarray(Image.open(path).convert("RGB"))
    r, g, b = (rgb[..., k].astype(int) for k in range(3))
    magenta = (r > 180) & (b > 180) & (g < 130) & (r - g > 90) & (b - g > 90)
    grown = magenta.copy()
    for dy in range(-2, 3):  # the overlay's anti-aliased rim
        for dx in range(-2, 3):
            grown |= np.roll(np.roll(magenta, dy, 0), dx, 1)
    return rgb, ~grown


def luminance(rgb: np.ndarray) -> np.ndarray:
    return rgb.astype(np.float64) @ LUMA


def saturation(rgb: np.ndarray) -> np.ndarray:
    x = rgb.astype(np.float64)
    hi, lo = x.max(-1), x.min(-1)
    return np.where(hi > 0, (hi - lo) / np.maximum(hi, 1e-9), 0.0)


def histogram(rgb: np.ndarray, keep: np.ndarray) -> np.ndarray:
    q = (rgb[keep].astype(int) * BINS) // 256
    idx = (q[:, 0] * BINS + q[:, 1]) * BINS + q[:, 2]
    h = np.bincount(idx, minlength=BINS ** 3).astype(np.float64)
    return h / h.sum()


def hellinger(p: np.ndarray, q: np.ndarray) -> float:
    return float(np.sqrt(max(0.0, 1.0 - np.sqrt(p * q).sum())))


def noise_estimate(rgb: np.ndarray) -> float:
    """Immerkaer's fast noise-variance estimate on the luminance, as a standard deviation."""
    y = luminance(rgb)
    k = (y[:-2, :-2] - 2 * y[:-2, 1:-1] + y[:-2, 2:]
         - 2 * y[1:-1, :-2] + 4 * y[1:-1, 1:-1] - 2 * y[1:-1, 2:]
         + y[2:, :-2] - 2 * y[2:, 1:-1] + y[2:, 2:])
    return float(np.sqrt(np.pi / 2) * np.abs(k).mean() / 6)


def stats(rgb: np.ndarray, keep: np.ndarray) -> dict:
    px = rgb[keep].astype(np.float64)
    y = luminance(rgb)[keep]
    s = saturation(rgb)[keep]
    out = {}
    for k, name in enumerate("RGB"):
        out[f"{name} mean"], out[f"{name} sd"] = px[:, k].mean(), px[:, k].std()
    out["luminance mean"], out["luminance sd"] = y.mean(), y.std()
    out["saturation mean"], out["saturation sd"] = s.mean(), s.std()
    for cls, sel in (("dark", y < DARK), ("bright", y > BRIGHT)):
        out[f"{cls} share"] = sel.mean()
        mean = px[sel].mean(0) if sel.any() else np.full(3, np.nan)
        out[f"{cls} colour"] = tuple(float(v) for v in mean)
    out["noise estimate"] = noise_estimate(rgb)
    return out


def regions(record: dict, rgb: np.ndarray, mask: np.ndarray) -> dict:
    """Mean colours of the objects, the floor (outside every box) and the boxes, from the record."""
    h, w = mask.shape
    in_box = np.zeros((h, w), bool)
    for src in record["sources"]:
        x, y, bw, bh = src["bbox"]
        in_box[int(y):int(np.ceil(y + bh)), int(x):int(np.ceil(x + bw))] = True
    # the box walls stand outside the interior's box by their thickness: widen a little
    grown = in_box.copy()
    for d in range(1, 6):
        grown |= np.roll(in_box, d, 0) | np.roll(in_box, -d, 0) | np.roll(in_box, d, 1) \
            | np.roll(in_box, -d, 1)
    objects = mask > 0
    sel = {"objects": objects, "floor": ~grown & ~objects, "boxes": in_box & ~objects}
    out = {}
    for name, m in sel.items():
        out[f"{name} share"] = m.mean()
        out[f"{name} colour"] = tuple(float(v) for v in rgb[m].mean(0)) if m.any() \
            else (np.nan,) * 3
        out[f"{name} luminance"] = float(luminance(rgb)[m].mean()) if m.any() else np.nan
    return out


def generated(world: str, n: int, seed: int, width: int, height: int, noise: float,
              blur: float) -> list[tuple[dict, np.ndarray, np.ndarray]]:
    from scenegen import scene
    from scenegen.config import GenConfig
    from scenegen.sim import Sim
    cfg = GenConfig(scenes=n, layout="boxes", world=world, seed=seed, width=width,
                    height=height, renderer="tiny", camera_noise=noise, blur=blur)
    sim = Sim("tiny")
    try:
        return [scene.build_scene(sim, cfg, i) for i in range(n)]
    finally:
        sim.close()


def _average(rows: list[dict]) -> dict:
    out = {}
    for k in rows[0]:
        vals = [r[k] for r in rows]
        if isinstance(vals[0], tuple):
            out[k] = tuple(float(np.nanmean([v[j] for v in vals])) for j in range(3))
        else:
            out[k] = float(np.nanmean(vals))
    return out


def _fmt(v) -> str:
    if isinstance(v, tuple):
        return "(" + ", ".join(f"{x:.0f}" for x in v) + ")"
    return f"{v:.3f}" if abs(v) < 1 else f"{v:.1f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reference", type=Path, help="a PFN-PIC image (not in this repository)")
    ap.add_argument("--scenes", type=int, default=12, help="boxes scenes a world (default 12)")
    ap.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    ap.add_argument("--worlds", nargs="+", default=["v1", "v2"], help="worlds (default v1 v2)")
    ap.add_argument("--width", type=int, default=640, help="image width (default 640)")
    ap.add_argument("--height", type=int, default=480, help="image height (default 480)")
    ap.add_argument("--camera-noise", type=float, default=0.0, dest="camera_noise",
                    help="camera_noise of the generated scenes (default 0)")
    ap.add_argument("--blur", type=float, default=0.0, help="blur of the generated scenes (default 0)")
    ap.add_argument("--save", type=Path, help="also write the generated images to this folder")
    ap.add_argument("--out", type=Path, help="also write the table to this file")
    args = ap.parse_args()
    if not args.reference.is_file():
        print(f"pfnpic_look: error: no image at {args.reference}", file=sys.stderr)
        return 2
    ref, keep = load_reference(args.reference)
    ref_hist = histogram(ref, keep)
    columns = {"PFN-PIC": stats(ref, keep)}
    columns["PFN-PIC"]["histogram distance"] = 0.0
    region_cols = {}
    pooled = {}
    for world in args.worlds:
        label = world
        scenes = generated(world, args.scenes, args.seed, args.width, args.height,
                           args.camera_noise, args.blur)
        rows, regs, hists = [], [], []
        for record, rgb, mask in scenes:
            all_px = np.ones(rgb.shape[:2], bool)
            row = stats(rgb, all_px)
            h = histogram(rgb, all_px)
            row["histogram distance"] = hellinger(h, ref_hist)
            rows.append(row)
            hists.append(h)
            regs.append(regions(record, rgb, mask))
            if args.save:
                args.save.mkdir(parents=True, exist_ok=True)
                Image.fromarray(rgb).save(args.save / f"{label}-{record['scene_id']}.png")
        name = f"{label} boxes"
        columns[name] = _average(rows)
        region_cols[name] = _average(regs)
        pooled[label] = np.mean(hists, axis=0)
    lines = [f"PFN-PIC look: the reference image ({ref.shape[1]}x{ref.shape[0]}, "
             f"{(~keep).mean():.1%} of its pixels, the annotation overlay, left out) against "
             f"{args.scenes} generated boxes scenes a world ({args.width}x{args.height}, "
             f"TinyRenderer, seed {args.seed}, camera_noise {args.camera_noise:g}, blur "
             f"{args.blur:g}); generated figures are means over the scenes", ""]
    names = list(columns)
    keys = list(columns["PFN-PIC"])
    lines.append(f"{'statistic':<22}" + "".join(f"{n:>18}" for n in names))
    for k in keys:
        lines.append(f"{k:<22}" + "".join(f"{_fmt(columns[n][k]):>18}" for n in names))
    lines.append("")
    for label in pooled:
        lines.append(f"pooled {label} histogram vs PFN-PIC: Hellinger "
                     f"{hellinger(pooled[label], ref_hist):.3f}")
    if len(args.worlds) >= 2:
        a, b = args.worlds[:2]
        lines.append(f"pooled {a} vs pooled {b}: Hellinger {hellinger(pooled[a], pooled[b]):.3f}")
    lines.append("")
    lines.append("generated regions (from the records: mask, source boxes)")
    rnames = list(region_cols)
    lines.append(f"{'region':<22}" + "".join(f"{n:>18}" for n in rnames))
    for k in region_cols[rnames[0]]:
        lines.append(f"{k:<22}" + "".join(f"{_fmt(region_cols[n][k]):>18}" for n in rnames))
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
