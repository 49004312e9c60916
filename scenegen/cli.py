"""``scenegen`` command line.  Thin: parse, then call the library.

    scenegen [--scenes N --layout boxes|room|mixed --out DIR --seed S --workers W ...]
    scenegen instruct DIR [--per-target K --seed S --phrasing v1|v2 --ambiguous-rate R ...]
    scenegen inspect DIR [--json]
    scenegen validate DIR
    scenegen merge OUT SHARD_DIR...
    scenegen export-coco DIR [--out FILE] [--split train|val|test]
"""
from __future__ import annotations

import argparse
import difflib
import json
import sys

from . import __version__
from .config import ConfigError, GenConfig, build, load_file, parse_range, parse_shard
from .dataset import SPLITS, DatasetError
from .worlds import WORLDS

SUBCOMMANDS = ("generate", "instruct", "inspect", "validate", "merge", "export-coco")
PHRASINGS = ("v1", "v2")  # as language.instruct.PHRASINGS; the parser stays import-light


def _range_arg(name):
    def parse(text):
        try:
            return parse_range(text, name)
        except ConfigError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    return parse


def _shard_arg(text):
    try:
        return parse_shard(text)
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _per_world(name: str) -> str:
    def text(v):
        return ("on" if v else "off") if isinstance(v, bool) else "%d-%d" % v
    return ", ".join(f"{w.name}: {text(getattr(w, name))}" for w in WORLDS.values())


def generate_parser() -> argparse.ArgumentParser:
    d = GenConfig()
    ap = argparse.ArgumentParser(
        prog="scenegen", allow_abbrev=False, argument_default=argparse.SUPPRESS,
        description="Generate a fetchlab dataset of PyBullet scenes.  Other commands: "
                    + ", ".join(SUBCOMMANDS[1:]) + " (scenegen COMMAND --help).")
    ap.add_argument("--version", action="version", version=f"scenegen {__version__}")
    ap.add_argument("--config", help="TOML or YAML file with any of these settings; flags "
                    "override it (default: none)")
    ap.add_argument("--scenes", type=int, help=f"number of scenes (default {d.scenes})")
    ap.add_argument("--layout", choices=["boxes", "room", "mixed"],
                    help=f"scene layout (default {d.layout})")
    ap.add_argument("--world", choices=list(WORLDS),
                    help=f"what scenes hold: v1 is the world of datasets made before v2 and "
                         f"regenerates them byte for byte (default {d.world})")
    ap.add_argument("--out", help="output folder (default ./dataset)")
    ap.add_argument("--seed", type=int, help=f"base seed (default {d.seed})")
    ap.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    ap.add_argument("--width", type=int, help=f"image width (default {d.width})")
    ap.add_argument("--height", type=int, help=f"image height (default {d.height})")
    ap.add_argument("--box-objects", type=_range_arg("--box-objects"), dest="box_objects",
                    help="objects per boxes scene, MIN-MAX (default %d-%d)" % d.box_objects)
    ap.add_argument("--room-objects", type=_range_arg("--room-objects"), dest="room_objects",
                    help="objects per room scene, MIN-MAX (default: the world's, "
                         + _per_world("room_objects") + ")")
    ap.add_argument("--room-sources", type=_range_arg("--room-sources"), dest="room_sources",
                    help="furniture pieces per room, MIN-MAX (default: the world's, "
                         + _per_world("room_sources") + ")")
    ap.add_argument("--mixed-room-share", type=float, dest="mixed_room_share",
                    help=f"share of room scenes in mixed (default {d.mixed_room_share})")
    ap.add_argument("--min-visible", type=float, dest="min_visible",
                    help=f"visible fraction below which an object is no candidate "
                         f"(default {d.min_visible})")
    ap.add_argument("--settle-max-steps", type=int, dest="settle_max_steps",
                    help=f"cap on physics steps while settling (default {d.settle_max_steps})")
    ap.add_argument("--shadows", action=argparse.BooleanOptionalAction,
                    help="render shadows, about 2x the render time (default: the world's, "
                         + _per_world("shadows") + ")")
    ap.add_argument("--renderer", metavar="{auto,tiny,egl}",
                    help="auto: EGL where a GPU renders it (checked first), else TinyRenderer; "
                         "tiny: TinyRenderer, the reference, on every machine; egl: EGL or a "
                         f"one-line error; world v1's auto is tiny (default {d.renderer})")
    ap.add_argument("--camera-noise", metavar="SIGMA", dest="camera_noise",
                    help="sensor noise added to the RGB image, standard deviation in 8-bit "
                         "levels; masks, boxes and poses unchanged (default 0 = off)")
    ap.add_argument("--blur", metavar="PX",
                    help="Gaussian blur of the RGB image, standard deviation in pixels; masks "
                         "never blurred (default 0 = off)")
    ap.add_argument("--shard", type=_shard_arg, help="make only shard K of N, 0 <= K < N (default: every scene)")
    ap.add_argument("--previews", action="store_true",
                    help="also write previews/<scene>.png with boxes and labels drawn (default: off)")
    ap.add_argument("--name", help="dataset name in the manifest (default: folder name)")
    ap.add_argument("--instructions", type=int, metavar="K",
                    help="also write K templated instructions per target, as scenegen instruct "
                         "(default: none)")
    ap.add_argument("--phrasing", choices=PHRASINGS,
                    help="phrasing of the instructions that --instructions writes, as scenegen "
                         "instruct --phrasing (default v2)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    return ap


def cmd_generate(argv: list[str]) -> int:
    from .generate import generate

    args = vars(generate_parser().parse_args(argv))
    quiet = args.pop("quiet", False)
    per_target = args.pop("instructions", None)
    phrasing = args.pop("phrasing", None)
    if phrasing is not None and per_target is None:
        raise ConfigError("--phrasing applies to the instructions of --instructions K; give both")
    values = load_file(args.pop("config")) if "config" in args else {}
    values.update(args)
    cfg, opts = build(values)
    extra = {"phrasing": phrasing} if phrasing is not None else {}
    instruct_cfg = _instruct_config(per_target=per_target, **extra) if per_target is not None \
        else None
    print(f"scenegen: {_world_line(cfg)}", file=sys.stderr)
    from .sim import choose_renderer
    render = choose_renderer(cfg.renderer, cfg.world)  # may probe EGL in a child process
    summary = generate(cfg, opts, progress=not quiet, render=render,
                       announce=lambda r: print(f"scenegen: {r.line()}", file=sys.stderr))
    print(f"scenegen: {summary}")
    if instruct_cfg is not None:
        from .language import instruct_dataset
        result = instruct_dataset(opts.out, instruct_cfg, progress=not quiet)
        print(f"scenegen: {_instruct_line(result)}")
    return 0


def _world_line(cfg) -> str:
    """Which world and catalogue a run draws from, said before the first scene."""
    from .worlds import get_world
    info = get_world(cfg.world).catalogue_info()
    return f"world {cfg.world}; {info.get('description') or info['name']}"


def _instruct_config(**kw):
    from .language import InstructConfig
    try:
        return InstructConfig(**kw)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def _instruct_line(result: dict) -> str:
    share = result["unique"] / max(1, result["templated"])
    return (f"{result['templated']} templated instructions ({share:.0%} unique), "
            f"{result['kept']} human or imported kept")


def instruct_parser() -> argparse.ArgumentParser:
    from .language import InstructConfig

    d = InstructConfig()
    ap = argparse.ArgumentParser(prog="scenegen instruct", allow_abbrev=False,
                                 description="Write templated instructions for every target.")
    ap.add_argument("dataset", help="dataset folder made by scenegen")
    ap.add_argument("--per-target", type=int, default=d.per_target, dest="per_target",
                    help=f"instructions per target object (default {d.per_target})")
    ap.add_argument("--seed", type=int, default=d.seed, help=f"instruction seed (default {d.seed}); "
                    "combined with the dataset's own seed")
    ap.add_argument("--phrasing", choices=PHRASINGS, default=d.phrasing,
                    help="v1: the short templates (annotator template-v1); v2: longer, "
                         "people-like phrasing (template-v2) (default %(default)s)")
    for name, help_ in (("ambiguous_rate", "share deliberately under-specified"),
                        ("over_rate", "share over-specified"),
                        ("destination_rate", "share with a destination clause"),
                        ("negation_rate", "chance a colour contrast is said as a negation"),
                        ("typo_rate", "share with one typo"),
                        ("casual_rate", "share with casual openers")):
        ap.add_argument("--" + name.replace("_", "-"), type=float, default=getattr(d, name),
                        dest=name, help=f"{help_} (default {getattr(d, name)})")
    ap.add_argument("--quiet", action="store_true", help="no progress bar (default: shown)")
    return ap


def cmd_instruct(argv: list[str]) -> int:
    from .language import instruct_dataset

    args = vars(instruct_parser().parse_args(argv))
    root, quiet = args.pop("dataset"), args.pop("quiet")
    result = instruct_dataset(root, _instruct_config(**args), progress=not quiet)
    print(f"scenegen instruct: {_instruct_line(result)} in {root}")
    return 0


def inspect_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scenegen inspect", allow_abbrev=False,
                                 description="Counts per category, colour and source.")
    ap.add_argument("dataset", help="dataset folder")
    ap.add_argument("--json", action="store_true", help="print JSON instead of text (default: text)")
    return ap


def cmd_inspect(argv: list[str]) -> int:
    from .dataset import Dataset
    from .inspection import render_text, summarise

    args = inspect_parser().parse_args(argv)
    summary = summarise(Dataset(args.dataset))
    print(json.dumps(summary, indent=2) if args.json else render_text(summary))
    return 0


def validate_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scenegen validate", allow_abbrev=False,
                                 description="Check a dataset folder against the contract.")
    ap.add_argument("dataset", help="dataset folder")
    ap.add_argument("--no-images", action="store_true",
                    help="skip the image checks (default: every image and mask is checked)")
    return ap


def cmd_validate(argv: list[str]) -> int:
    from .dataset import validate_dataset

    args = validate_parser().parse_args(argv)
    errors = validate_dataset(args.dataset, check_images=not args.no_images)
    for e in errors:
        print(e, file=sys.stderr)
    if errors:
        print(f"scenegen validate: {len(errors)} problem(s) in {args.dataset}", file=sys.stderr)
        return 1
    print(f"scenegen validate: {args.dataset} follows the dataset contract")
    return 0


def merge_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scenegen merge", allow_abbrev=False,
                                 description="Join the shard folders of one dataset.")
    ap.add_argument("out", help="new folder for the merged dataset")
    ap.add_argument("shards", nargs="+", help="folders made with --shard K/N")
    ap.add_argument("--name", help="dataset name in the manifest (default: the OUT folder's name)")
    return ap


def cmd_merge(argv: list[str]) -> int:
    from .merge import merge

    args = merge_parser().parse_args(argv)
    ds = merge(args.out, args.shards, args.name)
    print(f"scenegen merge: {ds.manifest['counts']['scenes']} scenes in {args.out}")
    return 0


def export_coco_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scenegen export-coco", allow_abbrev=False,
                                 description="Write COCO instances JSON (ids from 1).")
    ap.add_argument("dataset", help="dataset folder")
    ap.add_argument("--out", help="output JSON (default DATASET/coco_<split|all>.json)")
    ap.add_argument("--split", choices=SPLITS, help="only this split (default: every scene)")
    return ap


def cmd_export_coco(argv: list[str]) -> int:
    from .coco import export_coco

    args = export_coco_parser().parse_args(argv)
    path = export_coco(args.dataset, args.out, args.split)
    print(f"scenegen export-coco: wrote {path}")
    return 0


COMMANDS = {"generate": cmd_generate, "instruct": cmd_instruct, "inspect": cmd_inspect,
            "validate": cmd_validate, "merge": cmd_merge, "export-coco": cmd_export_coco}
# Each command's parser, for `--help` and for the test that checks the docs against them.
PARSERS = {"generate": generate_parser, "instruct": instruct_parser, "inspect": inspect_parser,
           "validate": validate_parser, "merge": merge_parser, "export-coco": export_coco_parser}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    from .generate import SceneFailed

    command = "generate"
    if argv and argv[0] in COMMANDS:
        command = argv.pop(0)
    elif argv and not argv[0].startswith("-"):
        near = difflib.get_close_matches(argv[0], COMMANDS, n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        print(f"scenegen: error: unknown command '{argv[0]}'{hint}; commands: "
              f"{', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    try:
        return COMMANDS[command](argv)
    except (ConfigError, DatasetError) as e:
        print(f"scenegen: error: {e}", file=sys.stderr)
        return 2
    except SceneFailed as e:
        print(f"scenegen: error: {e}; finished scenes are kept", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("scenegen: interrupted; finished scenes are kept, run the same command again to "
              "resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
