"""Hand-built scene records for language tests (no PyBullet needed: the language layer reads
records only)."""
from __future__ import annotations

BOX_CENTRES = {"tl": (-0.195, 0.155), "tr": (0.195, 0.155), "bl": (-0.195, -0.155),
               "br": (0.195, -0.155)}
BOX_NAMES = {"tl": "top left box", "tr": "top right box", "bl": "bottom left box",
             "br": "bottom right box"}


def box_scene(objects, scene_id="s000001", index=1, split="train"):
    """objects: (object_id, category, color, size, source_id, x, y) with x, y relative to the box."""
    sources = [{"source_id": sid, "name": BOX_NAMES[sid], "kind": "box", "bbox": [0, 0, 10, 10],
                "surfaces": [{"surface_id": "inside", "name": "inside", "bbox": [0, 0, 10, 10],
                              "height": 0.01, "clearance": 0.3, "center": list(c),
                              "half": [0.18, 0.14]}]} for sid, c in BOX_CENTRES.items()]
    objs = []
    for oid, cat, color, size, src, x, y in objects:
        cx, cy = BOX_CENTRES[src]
        objs.append({"object_id": oid, "category": cat, "color": color, "size": size,
                     "asset": f"procedural:{cat}", "source_id": src, "surface_id": "inside",
                     "bbox": [1, 1, 5, 5], "visible_fraction": 1.0,
                     "position": [cx + x, cy + y, 0.05], "extent": [0.05, 0.05, 0.05]})
    return {"scene_id": scene_id, "index": index, "seed": index, "layout": "boxes", "split": split,
            "image": f"images/{scene_id}.png", "width": 640, "height": 480,
            "camera": {"view": [0.0] * 16, "projection": [0.0] * 16},
            "sources": sources, "objects": objs, "occluded": []}
