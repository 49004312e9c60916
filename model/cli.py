"""``mtcm`` (or ``python -m model``): train, eval, predict, import-pfnpic.

    mtcm train DATASET... --out runs/full-s0 [--variant full --delta-c 50 --seed 0 --epochs 30]
    mtcm eval CHECKPOINT DATASET [--split test] [--json]
    mtcm predict CHECKPOINT DATASET --run NAME [--split test]
    mtcm experiment DATASET... --out DIR [--seeds 5 --variants mtcm,lab,lab+tab,full
                                          --delta-c 0,50,100 --jobs 2 --skip mtcm:3]
    mtcm explain CHECKPOINT DATASET --out DIR [--split test --n 8]
    mtcm compare BASE_EXPERIMENT NEW_EXPERIMENT [--out compare.md]
    mtcm tables EXPERIMENT_OR_CSV... --out DIR
    mtcm import-pfnpic PFN_PIC_DATASET_DIR --out DIR [--lang en]
    mtcm adapt-vision DATASET... --out lite0-adapted.pth [--epochs 4 --seed 0]
"""
from __future__ import annotations

import argparse
import json
import sys

from scenegen.dataset import SPLITS, DatasetError

from .errors import WorkerDied


def _train(args) -> int:
    from .config import TrainConfig, preset
    from .train import train
    model_kw, train_kw = _model_kw(args)
    cfg = preset(args.preset, variant=args.variant, norm=args.norm, **model_kw)
    auto = (args.backbone == "efficientnet-lite0" and args.vision_weights is None  # and 1 process
            and __import__("os").environ.get("WORLD_SIZE", "1") == "1")
    tcfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, seed=args.seed,
                       patience=args.patience, delta_c=args.delta_c, float64=args.float64,
                       adapt_vision=auto if args.adapt_vision is None else args.adapt_vision,
                       **train_kw)
    result = train(args.datasets, cfg, tcfg, args.out, progress=not args.quiet, resume=args.resume,
                   checkpoint_seconds=args.checkpoint_minutes * 60 or None)
    if int(__import__("os").environ.get("RANK", "0")) != 0:
        return 0
    print(f"mtcm train: best val top-1 {result['best_val_top1']:.4f} after {result['epochs']} "
          f"epochs; checkpoints in {args.out}/best.pt and last.pt")
    return 0


def _eval(args) -> int:
    from .data import scored_split
    from .train import encoder_kw, evaluate, load_checkpoint, load_sets
    model, cfg, tcfg, _ = load_checkpoint(args.checkpoint)
    sets = load_sets([args.dataset], tcfg.delta_c, progress=not args.quiet, **encoder_kw(tcfg))
    res = evaluate(model, scored_split(sets, args.split), sets)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"{args.split or 'all'}: n={res['n']}  top-1 {res['top1']:.4f}  source {res['source']:.4f}")
    for group in ("by_layout", "by_origin", "by_tag"):
        print(f"{group.replace('_', ' ')}:")
        for k, v in res[group].items():
            source = f"  source {v['source']:.4f}" if "source" in v else ""
            print(f"  {k:<18} n={v['n']:<6} top-1 {v['top1']:.4f}{source}")
    gap = res.get("same_targets")
    if gap:
        print(f"same targets, templated against people's language: {gap['targets']} targets, "
              f"template {gap['template']:.4f}, human {gap['human']:.4f}, gap "
              f"{gap['gap']:+.4f} (95 % CI {gap['ci95'][0]:+.4f} to {gap['ci95'][1]:+.4f})")
    if res["by_named"]:
        print("named in the instruction -> the chosen object has it too:")
        for k, v in res["by_named"].items():
            print(f"  {k:<18} n={v['n']:<6} {v['shared']:.4f}")
    if res["confusions"]:
        print("most frequent confusions (target -> chosen):")
        for c in res["confusions"]:
            print(f"  {c['target']} -> {c['chosen']}: {c['count']}")
    return 0


def _predict(args) -> int:
    from .train import predict
    if args.image:  # the robot-side path: one image, its boxes, one instruction
        from .predict_one import predict_one
        print(json.dumps(predict_one(args), indent=2))
        return 0
    if not (args.dataset and args.run):
        raise ValueError("mtcm predict needs DATASET and --run NAME, or --image with --boxes "
                         "and --text")
    path = predict(args.checkpoint, args.dataset, args.run, args.split, progress=not args.quiet)
    print(f"mtcm predict: wrote {path}")
    return 0


def _explain(args) -> int:
    from .explain import explain
    paths = explain(args.checkpoint, args.dataset, args.out, args.split, args.n,
                    progress=not args.quiet)
    print(f"mtcm explain: wrote {len(paths)} pictures to {args.out}")
    return 0


def _experiment(args) -> int:
    from .protocol.experiment import run_protocol
    model_kw, train_kw = _model_kw(args)
    seeds = tuple(range(args.first_seed, args.first_seed + args.seeds))
    rows = run_protocol(args.datasets, args.out, args.variants, seeds, args.delta_c,
                        args.epochs, args.preset, args.split, progress=not args.quiet,
                        model_kw=model_kw, train_kw=train_kw, jobs=args.jobs, skip=args.skip)
    print(f"mtcm experiment: {len(rows)} runs; tables in {args.out}/tables.md, results.csv and "
          "ablation.png")
    return 0


def _compare(args) -> int:
    from .protocol.compare import compare, markdown
    table = compare(args.base, args.new)
    text = markdown(table, args.base, args.new)
    print(text, end="")
    if args.out:
        from pathlib import Path
        Path(args.out).write_text(text)
        table.to_csv(Path(args.out).with_suffix(".csv"), index=False)
        print(f"mtcm compare: wrote {args.out} and {Path(args.out).with_suffix('.csv')}")
    return 0


def _tables(args) -> int:
    from .protocol.gather import write_gathered
    rows = write_gathered(args.sources, args.out)
    n = len(args.sources)
    print(f"mtcm tables: {len(rows)} run{'s' * (len(rows) != 1)} from {n} "
          f"source{'s' * (n != 1)}; tables in {args.out}/tables.md, results.csv and "
          "ablation.png")
    return 0


def _import(args) -> int:
    from .pfnpic import import_pfnpic
    r = import_pfnpic(args.source, args.out, args.lang, args.split_x, args.split_y)
    print(f"mtcm import-pfnpic: {r['scenes']} images, {r['instructions']} instructions "
          f"into {args.out}")
    return 0


def _adapt(args) -> int:
    from .adapt import adapt_vision
    from .config import AdaptConfig
    cfg = AdaptConfig(epochs=args.epochs, lr=args.lr, batch_size=args.batch_size,
                      seed=args.seed, flip=args.flip, from_block=args.from_block)
    report = adapt_vision(args.datasets, args.out, cfg, args.vision_weights,
                          progress=not args.quiet)
    last = report["history"][-1]
    val = ", ".join(f"{a} {last[f'val_{a}']:.3f}" for a in ("category", "color")
                    if last.get(f"val_{a}") is not None)
    print(f"mtcm adapt-vision: {report['objects']['train']} train objects, {cfg.epochs} epochs"
          f"{'; val ' + val if val else ''}; wrote {args.out} (train with --vision-weights "
          f"{args.out})")
    return 0


def _betas(text: str) -> tuple[float, float]:
    try:
        b1, b2 = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers like 0.9,0.99, got {text!r}")
    if not (0 <= b1 < 1 and 0 <= b2 < 1):
        raise argparse.ArgumentTypeError(f"Adam betas must lie in [0, 1), got {text!r}")
    return b1, b2


def _checked(what: str, cast, kind: str, ok, need: str):
    """An argument type: ``cast`` the text, then ``ok`` it; ``what`` names it in the error."""
    def parse(text: str):
        try:
            value = cast(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}")
        if not ok(value):
            raise argparse.ArgumentTypeError(f"{what} must {need}, got {text}")
        return value
    return parse


def _at_least_one(what: str):
    """A whole number >= 1."""
    return _checked(what, int, "a whole number", lambda n: n >= 1, "be at least 1")


def _whole_not_negative(what: str):
    """A whole number >= 0."""
    return _checked(what, int, "a whole number", lambda n: n >= 0, "be 0 or more")


def _positive_float(what: str):
    return _checked(what, float, "a number", lambda x: 0 < x < float("inf"),
                    "be positive and finite")


def _seed(what: str):
    """A seed numpy's global generator takes (seed_everything), checked before the features
    load rather than failing after them."""
    return _checked(what, int, "a whole number", lambda n: 0 <= n < 2**32,
                    "lie in 0 .. 4294967295")


def _probability(what: str):
    """A dropout rate: 1 would zero every feature, and torch refuses more."""
    return _checked(what, float, "a number", lambda x: 0 <= x < 1, "lie in [0, 1)")


def _inside_unit(what: str):
    """A share of the image strictly inside it: at 0 or 1 every box would fall on one side."""
    return _checked(what, float, "a number", lambda x: 0 < x < 1, "lie strictly between 0 and 1")


def _split_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--split", choices=[*SPLITS, "all"], default="test",
                   help="the split to score (default test; all: every instruction)")


def _listed(item, kind: str):
    """A comma-separated list, each item through ``item`` (which raises ValueError or
    ArgumentTypeError on a bad one; ``kind`` says what an item must be).  Checked here, so
    that a mistyped item fails before minutes of feature loading rather than after them."""
    def parse(text: str) -> tuple:
        values = []
        for part in (x.strip() for x in text.split(",")):
            try:
                values.append(item(part))
            except (ValueError, argparse.ArgumentTypeError):
                raise argparse.ArgumentTypeError(f"{part!r} is not {kind} (in {text!r})")
        if len(set(values)) < len(values):
            raise argparse.ArgumentTypeError(f"an item is given twice in {text!r}")
        return tuple(values)
    return parse


def _variant(text: str) -> str:
    from .config import VARIANTS
    if text not in VARIANTS:
        raise ValueError(text)
    return text


def _run_name(text: str) -> tuple[str, int, int | None]:
    """VARIANT:SEED or VARIANT:SEED:DELTA_C, as (variant, seed, delta_c or None)."""
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise ValueError(text)
    numbers = [int(x) for x in parts[1:]]  # ValueError on a word
    if min(numbers) < 0:
        raise ValueError(text)
    return (_variant(parts[0]), numbers[0], numbers[1] if len(numbers) == 2 else None)


def _not_negative(what: str):
    return _checked(what, float, "a number", lambda x: x >= 0 and x != float("inf"),
                    "be 0 or more, and finite")


D = " (default %(default)s)"
QUIET = "no progress bars (default: shown)"
CHECKPOINT = "a run's best.pt or last.pt"


def _model_options(p: argparse.ArgumentParser) -> None:
    """Options shared by train and experiment; defaults come from the config dataclasses."""
    from .config import LR_SCHEDULES, ModelConfig, TrainConfig
    mdef, tdef = ModelConfig(), TrainConfig()
    p.add_argument("--dropout", type=_probability("--dropout"), default=mdef.dropout,
                   help="dropout inside the MLPs and branches" + D)
    p.add_argument("--embed-dim", type=_at_least_one("a width"), default=None,
                   dest="embed_dim",
                   help="width of the joint space where the cosine is taken (default: the "
                   "preset's; see model/config.py)")
    p.add_argument("--input-dropout", type=_probability("--input-dropout"),
                   default=mdef.input_dropout, dest="input_dropout",
                   help="dropout on the branch outputs entering the perception MLPs" + D)
    p.add_argument("--branch-loss", choices=["embedding", "triplet"], default=mdef.branch_loss,
                   dest="branch_loss", help="form of J_l, J_t, J_c (see model/loss.py)" + D)
    p.add_argument("--negative-k", choices=["instruction", "candidate"], default=mdef.negative_k,
                   dest="negative_k", help="J_p's second negative: another object's instruction "
                   "(the paper) or a random candidate (see model/loss.py)" + D)
    p.add_argument("--relation-head", action=argparse.BooleanOptionalAction,
                   default=mdef.relation_head, dest="relation_head",
                   help="score landmarks and like-object comparisons (model/network.py)")
    p.add_argument("--landmark-attention", type=float, default=mdef.landmark_attention,
                   dest="landmark_attention", help="weight of J_lm, which shows the relation "
                   "head where a templated instruction's landmarks are (model/loss.py; needs "
                   "--relation-head or --landmark-relation); 0 = off" + D)
    p.add_argument("--landmark-relation", type=float, default=mdef.landmark_relation,
                   dest="landmark_relation", help="weight of J_rel: adds the landmark relation "
                   "(model/relations.py), taught by templated frames; 0 = off" + D)
    p.add_argument("--negation-relation", action=argparse.BooleanOptionalAction,
                   default=mdef.negation_relation, dest="negation_relation",
                   help="negation frames (\"not black\") teach the landmark relation too "
                   "(model/config.py; needs --landmark-relation)")
    p.add_argument("--kin-comparison", type=float, default=mdef.kin_comparison,
                   dest="kin_comparison", help="weight of J_kin and J_cmp: adds the comparison "
                   "among like objects (\"the rightmost tube\"; model/kin.py); 0 = off" + D)
    p.add_argument("--kin-position-weight", type=float, default=mdef.kin_position_weight,
                   dest="kin_position_weight", help="J_cmp's weight on a frame with a position "
                   "(model/config.py)" + D)
    p.add_argument("--language-source", type=float, default=mdef.language_source,
                   dest="language_source", help="weight of J_lsrc, the source from the "
                   "instruction alone (model/loss.py); 0 = the paper's five terms" + D)
    p.add_argument("--lr", type=_positive_float("--lr"), default=tdef.lr,
                   help="Adam's learning rate (see model/config.py on the paper's 2e-4)" + D)
    p.add_argument("--betas", type=_betas, default=tdef.betas,
                   help="Adam's beta1,beta2 (see model/config.py on the paper's 0.99,0.9)" + D)
    p.add_argument("--weight-decay", type=_not_negative("--weight-decay"),
                   default=tdef.weight_decay, dest="weight_decay", help="Adam's weight decay" + D)
    p.add_argument("--lr-schedule", choices=LR_SCHEDULES, default=tdef.lr_schedule,
                   dest="lr_schedule", help="constant, or cosine annealing to 0 over the run "
                   "(see model/config.py)" + D)
    p.add_argument("--text-encoder", default=None, dest="text_encoder", metavar="DIR",
                   help="a local Hugging Face BERT folder (default: all-MiniLM-L6-v2)")
    p.add_argument("--backbone", choices=["efficientnet-lite0", "resnet50"], default=tdef.backbone,
                   help="vision encoder; resnet50 needs --vision-weights" + D)
    p.add_argument("--vision-weights", default=None, dest="vision_weights", metavar="FILE",
                   help="torchvision ResNet-50 state dict (needed for --backbone resnet50), or an "
                   "EfficientNet-Lite0 one (mtcm adapt-vision writes one; default: ImageNet's, shipped)")


def _model_kw(args) -> tuple[dict, dict]:
    widths = {"embed_dim": args.embed_dim} if args.embed_dim else {}  # else the preset's own
    return ({"dropout": args.dropout, "input_dropout": args.input_dropout,
             "branch_loss": args.branch_loss, "relation_head": args.relation_head,
             "negative_k": args.negative_k, "language_source": args.language_source,
             "landmark_attention": args.landmark_attention,
             "landmark_relation": args.landmark_relation,
             "negation_relation": args.negation_relation,
             "kin_comparison": args.kin_comparison,
             "kin_position_weight": args.kin_position_weight, **widths},
            {"lr": args.lr, "betas": args.betas, "weight_decay": args.weight_decay,
             "lr_schedule": args.lr_schedule,
             "text_encoder": args.text_encoder, "backbone": args.backbone,
             "vision_weights": args.vision_weights})


def parser() -> argparse.ArgumentParser:
    from .config import VARIANTS, AdaptConfig
    ap = argparse.ArgumentParser(prog="mtcm", allow_abbrev=False, description="MTCM-AB")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train", allow_abbrev=False, help="train on one or more datasets")
    p.add_argument("datasets", nargs="+", help="dataset folders to train on (their train splits)")
    p.add_argument("--out", required=True, help="run folder for checkpoints (required)")
    p.add_argument("--variant", choices=VARIANTS, default="full",
                   help="mtcm (no attention), lab, lab+tab or full (MTCM-AB)" + D)
    p.add_argument("--preset", choices=["cpu", "paper"], default="cpu",
                   help="network widths: cpu (2.7 M parameters) or the paper's" + D)
    p.add_argument("--delta-c", type=_whole_not_negative("--delta-c"), default=50,
                   dest="delta_c", help="context margin in pixels (default 50)")
    p.add_argument("--seed", type=_seed("--seed"), default=0,
                   help="seed of the weights, negatives and batch order" + D)
    # The default recipe (docs/benchmarks.md): 8 cosine epochs train 600 mixed scenes in about
    # 30 minutes here, features included; 30 constant ones took over an hour.
    p.add_argument("--epochs", type=_at_least_one("--epochs"), default=8, help="most epochs" + D)
    p.add_argument("--batch-size", type=_at_least_one("--batch-size"), default=32,
                   dest="batch_size", help="instructions a batch" + D)
    p.add_argument("--patience", type=_at_least_one("--patience"), default=5,
                   help="stop after this many epochs without a better val top-1" + D)
    p.add_argument("--resume", action="store_true",
                   help="continue from OUT/last.pt (default: start afresh)")
    p.add_argument("--checkpoint-minutes", type=_not_negative("--checkpoint-minutes"),
                   default=10.0, dest="checkpoint_minutes",
                   help="also write last.pt inside an epoch this often, in minutes (0: at epoch "
                   "ends only)" + D)
    p.add_argument("--norm", choices=["batch", "layer"], default="batch",
                   help="batch (the paper) or layer (exact under torchrun)" + D)
    _model_options(p)
    p.set_defaults(lr_schedule="cosine")  # the default recipe's; mtcm experiment keeps constant
    p.add_argument("--float64", action="store_true",
                   help="train in double precision, for exact 1- vs N-process comparisons "
                   "(default: float32)")
    p.add_argument("--adapt-vision", action=argparse.BooleanOptionalAction, default=None,
                   dest="adapt_vision", help="first fine-tune the vision encoder on the "
                   "datasets' object labels, into OUT/vision-adapted.pth, as `mtcm adapt-vision` "
                   "with its defaults and --seed, starting from --vision-weights if given "
                   "(default: on, unless --vision-weights, --backbone resnet50 or torchrun)")
    p.add_argument("--quiet", action="store_true", help=QUIET)
    p.set_defaults(fn=_train)
    for name, fn, what in (("eval", _eval, "top-1 target and source accuracy, per tag and origin"),
                           ("predict", _predict, "write predictions/<run>.jsonl")):
        p = sub.add_parser(name, allow_abbrev=False, help=what)
        p.add_argument("checkpoint", help=CHECKPOINT)
        p.add_argument("dataset", help="dataset folder to score", nargs=None if name == "eval"
                       else "?")
        _split_option(p)
        p.add_argument("--quiet", action="store_true", help=QUIET)
        if name == "eval":
            p.add_argument("--json", action="store_true",
                           help="print the scores as JSON alone on stdout (default: a table)")
        else:
            p.add_argument("--run", help="name of predictions/<run>.jsonl, needed with DATASET "
                           "(default: none)")
            from .predict_one import add_options
            add_options(p)
        p.set_defaults(fn=fn)
    p = sub.add_parser("explain", allow_abbrev=False, help="attention pictures")
    p.add_argument("checkpoint", help=CHECKPOINT)
    p.add_argument("dataset", help="dataset folder")
    p.add_argument("--out", required=True, help="folder for the pictures (required)")
    _split_option(p)
    p.add_argument("--n", type=_at_least_one("--n"), default=8, help="how many instructions" + D)
    p.add_argument("--quiet", action="store_true", help=QUIET)
    p.set_defaults(fn=_explain)
    p = sub.add_parser("experiment", allow_abbrev=False, help="seeds x variants x delta_c")
    p.add_argument("datasets", nargs="+", help="dataset folders, as for mtcm train")
    p.add_argument("--out", required=True, help="experiment folder: runs/, tables.md, "
                   "results.csv (required)")
    p.add_argument("--variants", type=_listed(_variant,
                                              f"one of {', '.join(VARIANTS)}"),
                   default=VARIANTS, help="comma-separated (default: all four)")
    p.add_argument("--seeds", type=_at_least_one("--seeds"), default=5,
                   help="how many seeds a variant runs (default 5)")
    p.add_argument("--first-seed", type=_whole_not_negative("--first-seed"), default=0,
                   dest="first_seed", metavar="S",
                   help="seeds S .. S+seeds-1 (default 0): one protocol split over machines, "
                   "whose runs/ folders gathered into one --out and the whole command rerun "
                   "make one table")
    p.add_argument("--delta-c", type=_listed(_whole_not_negative("--delta-c"),
                                             "a whole number of pixels >= 0"),
                   default=(50,), dest="delta_c", help="context margins to sweep, e.g. 0,25,50,75,100,125,150 (default 50)")
    p.add_argument("--skip", type=_listed(_run_name, "VARIANT:SEED or VARIANT:SEED:DELTA_C"),
                   default=(), metavar="RUNS",
                   help="runs of the plan to leave out, e.g. mtcm:3,lab:3 (made elsewhere; "
                   "`mtcm tables` joins their rows), so the missing ones share one pool of jobs "
                   "(default: none)")
    p.add_argument("--epochs", type=_at_least_one("--epochs"), default=30,
                   help="most epochs a run" + D)
    p.add_argument("--preset", choices=["cpu", "paper"], default="cpu",
                   help="network widths: cpu or the paper's" + D)
    _split_option(p)
    p.add_argument("--jobs", type=_at_least_one("--jobs"), default=1,
                   help="runs at once, each in its own process with an equal share of the "
                   "cores (default 1)")
    _model_options(p)
    p.add_argument("--quiet", action="store_true", help=QUIET)
    p.set_defaults(fn=_experiment)
    p = sub.add_parser("compare", allow_abbrev=False,
                       help="two experiments paired by seed: is the change above seed noise?")
    p.add_argument("base", help="experiment folder (or its results.csv) without the change")
    p.add_argument("new", help="experiment folder (or its results.csv) with it")
    p.add_argument("--out", default=None, metavar="FILE.md",
                   help="also write the table there, and its rows beside it as .csv (default: "
                   "print only)")
    p.set_defaults(fn=_compare)
    p = sub.add_parser("tables", allow_abbrev=False,
                       help="one protocol's tables from the results of several parts")
    p.add_argument("sources", nargs="+", metavar="SOURCE",
                   help="experiment folder (or a results CSV): its rows, and its baselines")
    p.add_argument("--out", required=True,
                   help="folder for tables.md, results.csv and ablation.png (required)")
    p.set_defaults(fn=_tables)
    p = sub.add_parser("adapt-vision", allow_abbrev=False,
                       help="fine-tune EfficientNet-Lite0 on the datasets' object labels")
    p.add_argument("datasets", nargs="+", help="dataset folders whose objects' labels teach it")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="state dict to write (then: mtcm train --vision-weights FILE; required)")
    adef = AdaptConfig()
    p.add_argument("--epochs", type=_at_least_one("--epochs"), default=adef.epochs,
                   help="epochs over the crops" + D)
    p.add_argument("--seed", type=_seed("--seed"), default=adef.seed, help="seed" + D)
    p.add_argument("--lr", type=_positive_float("--lr"), default=adef.lr,
                   help="Adam's learning rate for the blocks" + D)
    p.add_argument("--batch-size", type=_at_least_one("--batch-size"), default=adef.batch_size,
                   dest="batch_size", help="crops a batch" + D)
    p.add_argument("--no-flip", action="store_false", dest="flip",
                   help="no mirrored crops (default: each crop also mirrored)")
    p.add_argument("--from-block", type=_at_least_one("--from-block"), default=None,
                   dest="from_block", metavar="N",
                   help="first block to fine-tune (default: 11, the one after nCAB's context "
                   "block 10; 10 or lower adapts the context map too)")
    p.add_argument("--vision-weights", default=None, dest="vision_weights", metavar="FILE",
                   help="start from this EfficientNet-Lite0 state dict (default: ImageNet's)")
    p.add_argument("--quiet", action="store_true", help=QUIET)
    p.set_defaults(fn=_adapt)
    p = sub.add_parser("import-pfnpic", allow_abbrev=False, help="PFN-PIC -> dataset contract")
    p.add_argument("source", help="PFN-PIC's dataset/ folder (en.train.jsonl, image_file/)")
    p.add_argument("--out", required=True, help="new dataset folder (required)")
    p.add_argument("--lang", default="en", choices=["en", "ja"],
                   help="which instruction files to read" + D)
    p.add_argument("--split-x", type=_inside_unit("--split-x"), default=0.49, dest="split_x",
                   help="where the left and right bins meet, as a share of the image's width" + D)
    p.add_argument("--split-y", type=_inside_unit("--split-y"), default=0.50, dest="split_y",
                   help="where the top and bottom bins meet, as a share of its height" + D)
    p.set_defaults(fn=_import)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if getattr(args, "split", None) == "all":
        args.split = None
    try:
        return args.fn(args)
    except (DatasetError, ValueError, FileNotFoundError, WorkerDied) as e:
        print(f"mtcm: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
