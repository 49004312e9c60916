"""The text encoder's share of a warm prediction, and what cheaper forms of it would change.

    python benchmarks/text_encoder_latency.py
    python benchmarks/text_encoder_latency.py --form bfloat16 --score runs/v2-ff-e8/best.pt data/freeform-dev-v2
    python benchmarks/text_encoder_latency.py --score runs/v2-ff-e8/best.pt data/freeform-dev-v2
    python benchmarks/text_encoder_latency.py --mtcm train data/tmpl600-v2 data/freeform-train --out runs/int8

Times one instruction through the offline MiniLM-L6 (the prediction path's text encoder) in
float32 on one thread (what ``Predictor`` uses) and on two, and through two cheaper copies: in
bfloat16 (``Predictor``'s default on CPUs with native bfloat16) and int8
(``torch.ao.quantization.quantize_dynamic`` on its Linear layers), with how far each copy's token
embeddings move from the float32 ones that every checkpoint was trained on.  With ``--score
CHECKPOINT DATASET`` it then scores the checkpoint on the dataset (``mtcm eval --split all``)
with ``--form``'s text features (cached under their own key) beside the float32 ones: what using
that form at prediction time alone would cost in accuracy.  With ``--mtcm ARGS`` it runs ``mtcm
ARGS`` with ``--form`` everywhere (features for training and scoring alike).
"""
from __future__ import annotations

import argparse
import copy
import statistics
from contextlib import contextmanager, nullcontext
import sys
import time
import warnings

import torch

from model.encoders import TextEncoder, native_bfloat16

TEXT = "pick up the grey salad dressing bottle next to the red ramekin in the top left box"


def median_ms(model, enc, threads: int, n: int = 40) -> tuple[float, torch.Tensor]:
    torch.set_num_threads(threads)
    times = []
    with torch.inference_mode():
        for _ in range(5 + n):  # 5 warm-up calls, then n timed ones
            t = time.perf_counter()
            out = model(**enc).last_hidden_state  # (1, T, 384)
            times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times[5:]), out


def int8_copy(model):
    with warnings.catch_warnings():  # its deprecation notice: torchao is not installed here
        warnings.simplefilter("ignore")
        return torch.ao.quantization.quantize_dynamic(copy.deepcopy(model), {torch.nn.Linear},
                                                      dtype=torch.qint8)


def cheaper_copy(model, form: str):
    """MiniLM in one of the cheaper forms the timing and scoring compare."""
    if form == "int8":
        return int8_copy(model)
    return copy.deepcopy(model).to(torch.bfloat16)


FORMS = ("int8", "bfloat16")


@contextmanager
def text_features_in(form: str):
    """Inside: every TextEncoder runs in ``form``, and text features are cached under a key of
    their own (the float32 ones stay untouched)."""
    import model.encoders as encoders
    import model.features as features

    encoder_ids, init = features.FeatureStore._encoder_ids, encoders.TextEncoder.__init__
    label = {"int8": "int8-dynamic", "bfloat16": "bfloat16"}[form]

    def form_ids(self):
        text_id, vision_id = encoder_ids(self)
        return f"{text_id}:{label}", vision_id

    def form_init(self, *args, **kw):
        if form == "bfloat16":  # the encoder's own precision option
            return init(self, *args, **{**kw, "precision": form})
        init(self, *args, **kw)
        self.model = int8_copy(self.model)

    features.FeatureStore._encoder_ids = form_ids
    encoders.TextEncoder.__init__ = form_init
    try:
        yield
    finally:
        features.FeatureStore._encoder_ids, encoders.TextEncoder.__init__ = encoder_ids, init


def score_with_cheaper_text(checkpoint: str, dataset: str, form: str) -> int:
    """``mtcm eval`` with float32, then with ``form``'s text features."""
    from model.cli import main as mtcm
    for label, context in (("float32 text features", nullcontext),
                           (f"{form} text features", lambda: text_features_in(form))):
        print(f"\n== mtcm eval {checkpoint} {dataset} --split all   ({label})", flush=True)
        with context():
            rc = mtcm(["eval", checkpoint, dataset, "--split", "all", "--quiet"])
        if rc:
            return rc
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--form", choices=FORMS, default="int8",
                    help="the cheaper form that --score and --mtcm use (default: int8)")
    ap.add_argument("--score", nargs=2, metavar=("CHECKPOINT", "DATASET"),
                    help="also score CHECKPOINT on DATASET with float32 and with --form's text "
                    "features (default: timing only)")
    ap.add_argument("--mtcm", nargs=argparse.REMAINDER, metavar="ARGS",
                    help="instead, run `mtcm ARGS` with --form's text features throughout "
                    "(default: off)")
    args = ap.parse_args()
    if args.mtcm:
        from model.cli import main as mtcm
        with text_features_in(args.form):
            return mtcm(args.mtcm)
    te = TextEncoder()
    enc = te.tokenizer([TEXT], return_tensors="pt")
    base, ref = median_ms(te.model, enc, 1)
    two, _ = median_ms(te.model, enc, 2)
    print(f"MiniLM-L6, one instruction of {enc['input_ids'].shape[1]} tokens, median of 40 calls; "
          f"native bfloat16 on this CPU: {'yes' if native_bfloat16() else 'no'}")
    print(f"  float32, 1 thread (Predictor's)   {base:6.2f} ms   baseline")
    print(f"  float32, 2 threads                {two:6.2f} ms   {two / base:.2f} x")
    for form, label in (("bfloat16", "bfloat16, 1 thread      "), ("int8", "int8 dynamic, 1 thread  ")):
        ms, out = median_ms(cheaper_copy(te.model, form), enc, 1)
        cos = torch.nn.functional.cosine_similarity(ref, out.float(), dim=-1)[0]  # (T,)
        print(f"  {label}          {ms:6.2f} ms   {ms / base:.2f} x; token embeddings' cosine to "
              f"float32: mean {cos.mean():.5f}, min {cos.min():.5f}")
    return score_with_cheaper_text(*args.score, args.form) if args.score else 0


if __name__ == "__main__":
    sys.exit(main())
