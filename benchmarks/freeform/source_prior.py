"""Does the source the instruction names (J_lsrc's head, from the language alone) help pick the
target when added to each candidate's score?  score + alpha * log p(candidate's source | words),
for a few alphas, over every candidate source ("all") or box slots only ("box"), by origin.

    python benchmarks/freeform/source_prior.py RUN/best.pt data/freeform-dev data/tmpl600:val

A dataset may carry ":split" (default: every instruction).  Prints top-1 per alpha.
"""
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from model.data import collate, scored_split  # noqa: E402
from model.train import encoder_kw, forward, load_checkpoint, load_sets  # noqa: E402

if len(sys.argv) < 3 or sys.argv[1] in ("-h", "--help"):
    raise SystemExit(__doc__)
ck = sys.argv[1]; roots = sys.argv[2:]
model, cfg, tcfg, _ = load_checkpoint(ck)
for root in roots:
    split = root.split(':')[1] if ':' in root else 'all'
    root = root.split(':')[0]
    (fs,) = load_sets([root], tcfg.delta_c, False, **encoder_kw(tcfg))
    samples = scored_split([fs], None if split == 'all' else split)
    res_by = {}
    alphas = [0, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0]
    hits = {(a, m): [] for a in alphas for m in ('all', 'box')}
    origin = []
    with torch.no_grad():
        for i in range(0, len(samples), 64):
            chunk = samples[i:i+64]
            b = collate(chunk, [fs]); r = forward(model, b)
            lp = torch.log_softmax(r['lang_source_logits'], 1)  # (B,S)
            prior = lp[b['owner'], b['slots']]  # (M,)
            isbox = b['slots'] < 4
            for j, s in enumerate(chunk):
                idx = torch.nonzero(b['owner'] == j).squeeze(1)
                for a in alphas:
                    for m in ('all', 'box'):
                        pr = prior[idx] if m == 'all' else torch.where(isbox[idx], prior[idx], torch.zeros_like(prior[idx]))
                        sc = r['score'][idx] + a * pr
                        hits[(a, m)].append(int(torch.argmax(sc)) == s.target)
            origin += [s.instruction['origin'] for s in chunk]
    origin = np.array(origin)
    for m in ('all', 'box'):
        row = []
        for a in alphas:
            h = np.array(hits[(a, m)])
            row.append(f"a={a}: " + " ".join(f"{o}={h[origin==o].mean():.4f}" for o in sorted(set(origin))))
        print(root, split, m, "\n  " + "\n  ".join(row))
