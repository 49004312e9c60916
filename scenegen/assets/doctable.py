"""The tables of docs/catalogue.md, written from the catalogue's own data.

    python -m scenegen.assets.doctable --write docs/catalogue.md   # refresh the tables
    python -m scenegen.assets.doctable --check docs/catalogue.md   # exit 1 if they are stale

Each table sits between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->`` lines; the text
around them is left alone.  With the ``assets`` extra installed the tables list every model.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from . import library
from .catalogue import catalogue_info, category_table, colour_table, tint_colours, world_categories


def counts_table() -> str:
    info = catalogue_info()
    rows = [("categories", info["categories"]), ("models (catalogue entries)", info["models"]),
            ("distinct models (geometry and texture)", info["distinct_models"]),
            ("mesh models", info["mesh_models"]),
            ("of which textured", info["textured_mesh_models"]),
            ("of which tinted (untextured, drawn in their category's colours)",
             info["tinted_mesh_models"]),
            ("distinct mesh geometries", info["distinct_geometries"]),
            ("procedural models (one per builder)", info["procedural_models"])]
    return "\n".join(["| what | count |", "|---|---:|"] + [f"| {a} | {b} |" for a, b in rows])


def categories_table() -> str:
    cats = world_categories()
    out = ["| category | synonyms | length (m) | shape words | models |", "|---|---|---|---|---|"]
    for name, row in category_table().items():
        cat = cats.get(name)
        builders = [m.id for m in cat.models if m.mesh is None] if cat else []
        meshes = [m for m in cat.models if m.mesh is not None] if cat else []
        models = ", ".join([f"`{b}`" for b in builders] + ([f"{len(meshes)} mesh"] if meshes else []))
        lo, hi = row["length"]
        out.append(f"| `{name}` | {', '.join(row['synonyms'])} | {lo:g}-{hi:g} | "
                   f"{', '.join(row['shape'])} | {models} |")
    return "\n".join(out)


def models_table() -> str:
    colours = colour_table()
    out = ["| model | category | colours | package | origin (as the package names it) |",
           "|---|---|---|---|---|"]
    for m in library.table():
        names = (f"tinted: {' / '.join(tint_colours(m.category))}" if m.tint
                 else "+".join(colours[m.id]["colors"]))
        out.append(f"| `{m.id}` | `{m.category}` | {names} | "
                   f"{m.dist} {m.version} ({m.licence['package']}) | {m.licence['origin']} |")
    return "\n".join(out)


def describe_lines() -> str:
    """What the generator says with the extra installed, and what a default install says."""
    from .catalogue import builtin_models
    return "\n".join(["```text", catalogue_info()["description"],
                      catalogue_info(builtin_models())["description"], "```"])


TABLES = {"describe": describe_lines, "counts": counts_table, "categories": categories_table, "models": models_table}


def refresh(text: str) -> str:
    for name, make in TABLES.items():
        pattern = re.compile(rf"(<!-- {name}:begin -->\n)(?:.*?\n)?(<!-- {name}:end -->)", re.S)
        if not pattern.search(text):
            raise SystemExit(f"no <!-- {name}:begin --> ... <!-- {name}:end --> block")
        text = pattern.sub(lambda mt: mt.group(1) + make() + "\n" + mt.group(2), text)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenegen.assets.doctable", description=__doc__)
    ap.add_argument("doc", type=Path)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true")
    mode.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    old = args.doc.read_text(encoding="utf-8")
    new = refresh(old)
    if args.check:
        print(f"{args.doc}: tables up to date" if new == old else f"{args.doc}: tables stale")
        return 0 if new == old else 1
    args.doc.write_text(new, encoding="utf-8")
    print(f"wrote the tables of {args.doc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
