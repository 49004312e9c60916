"""Where an epoch's forward time goes, per variant: the gradient-free mining pass scores every
candidate of a batch, so its cost is the network's forward over all of them.  Times the whole
forward and nCAB alone on a batch shaped like ds1000's (32 instructions, 640 candidates),
mtcm first as the baseline, on random inputs (the cost does not depend on the values).

    python benchmarks/profile_forward.py [--threads 1 --repeats 20]
"""
from __future__ import annotations

import argparse
import statistics
import time

import torch

from model.config import ModelConfig, preset
from model.network import build


def timed(fn, repeats: int) -> float:
    fn()  # warm-up: kernels are chosen on the first call
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(allow_abbrev=False)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--candidates", type=int, default=640)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = ModelConfig()
    B, M = args.batch, args.candidates
    tokens, lengths = torch.randn(B, 20, cfg.text_dim), torch.full((B,), 20)
    f_t, x_r = torch.randn(M, cfg.target_dim), torch.rand(M, cfg.relation_dim)
    f_c = torch.randn(M, cfg.context_channels, cfg.context_size, cfg.context_size)
    owner = torch.arange(M) * B // M  # (M,) contiguous candidates per instruction
    print(f"forward over {M} candidates of {B} instructions, {args.threads} thread(s), "
          f"median of {args.repeats}")
    base = None
    for variant in ("mtcm", "lab", "lab+tab", "full"):
        model, _ = build(preset("cpu", variant=variant))
        model.eval()
        with torch.no_grad():
            whole = timed(lambda: model(tokens, lengths, f_t, f_c, x_r, owner), args.repeats)
            ncab = timed(lambda: model.ncab(f_c), args.repeats)
        base = base or whole
        print(f"{variant:<8} {whole:7.1f} ms ({whole / base:4.2f} x mtcm), of which nCAB "
              f"{ncab:6.1f} ms")


if __name__ == "__main__":
    main()
