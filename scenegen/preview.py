"""Preview images: a copy of each scene with source and object boxes and their labels drawn."""
from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

from .dataset import atomic_write_bytes

SOURCE_COLOURS = [(255, 60, 200), (40, 200, 255), (255, 170, 0), (120, 255, 80), (255, 80, 80)]


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizing
        return ImageFont.load_default()


def draw_preview(image: Image.Image, record: dict) -> Image.Image:
    img = image.convert("RGB").copy()
    draw = ImageDraw.Draw(img)
    size = max(9, record["height"] // 48)
    small = _font(size)
    colour = {}
    for i, src in enumerate(record["sources"]):
        c = colour[src["source_id"]] = SOURCE_COLOURS[i % len(SOURCE_COLOURS)]
        x, y, w, h = src["bbox"]
        draw.rectangle([x, y, x + w - 1, y + h - 1], outline=c, width=3)
        _label(draw, (x + 3, y + 3), f"{src['source_id']}: {src['name']}", c, small)
    for obj in record["objects"]:
        x, y, w, h = obj["bbox"]
        c = colour[obj["source_id"]]
        draw.rectangle([x, y, x + w - 1, y + h - 1], outline=c, width=1)
        _label(draw, (x, max(0, y - size - 3)),
               f"{obj['object_id']} {obj['color']} {obj['category'].replace('_', ' ')}", c, small)
    for obj in record.get("occluded", []):
        if obj["bbox"]:
            x, y, w, h = obj["bbox"]
            draw.rectangle([x, y, x + w - 1, y + h - 1], outline=(128, 128, 128), width=1)
    return img


def _label(draw: ImageDraw.ImageDraw, xy, text: str, colour, font) -> None:
    left, top, right, bottom = draw.textbbox(xy, text, font=font)
    draw.rectangle([left - 1, top - 1, right + 1, bottom + 1], fill=(0, 0, 0))
    draw.text(xy, text, fill=colour, font=font)


def write_preview(root: Path, record: dict) -> Path:
    import io
    root = Path(root)
    with Image.open(root / record["image"]) as im:
        img = draw_preview(im, record)
    out = root / "previews" / f"{record['scene_id']}.png"
    buf = io.BytesIO()
    img.save(buf, format="PNG", compress_level=3)
    atomic_write_bytes(out, buf.getvalue())
    return out
