"""Parameter counts of the presets, beside the paper's 27.5 M: with the shipped encoders' input
widths and with the paper's (ResNet-50 and bert-large), and the Bi-LSTM's share, which is
where the paper's figure and its printed widths part.  Builds the networks; reads no data.

    python benchmarks/count_params.py [--variant full]
"""
from __future__ import annotations

import argparse

from model.config import VARIANTS, preset
from model.network import build

# Input widths (train.fit_dims reads them off the features): text, target (+ 64 colour bins),
# context channels.  ResNet-50's layer3 map is 1024 channels; bert-large's tokens are 1024-d.
ENCODERS = {"MiniLM + EfficientNet-Lite0 (shipped)": (384, 1280 + 64, 112),
            "bert-large + ResNet-50 (the paper's)": (1024, 2048 + 64, 1024)}
PAPER_M = 27.5


def count(module) -> int:
    return sum(p.numel() for p in module.parameters())


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--variant", choices=VARIANTS, default="full")
    args = p.parse_args(argv)
    print(f"| preset | encoders | parameters | of which Bi-LSTM | against the paper's {PAPER_M} M |")
    print("|---|---|---|---|---|")
    for name in ("cpu", "paper"):
        for enc, (text, target, context) in ENCODERS.items():
            cfg = preset(name, variant=args.variant, text_dim=text, target_dim=target,
                         context_channels=context)
            model, _ = build(cfg)
            n, lstm = count(model), count(model.lab.lstm)
            print(f"| {name} | {enc} | {n / 1e6:.2f} M | {lstm / 1e6:.2f} M | "
                  f"{n / 1e6 / PAPER_M:.2f} x |")


if __name__ == "__main__":
    main()
