"""Does fine-tuning MiniLM's top transformer layers help people's instructions?  MTCM-AB reads
frozen, cached last-layer MiniLM tokens.  This probe caches MiniLM's hidden states at the input
of layer L-k instead, runs a trainable copy of the top k BertLayers (the same local weights) on
them inside the network, and hands their output to LAB exactly where the cached tokens went.
Everything else is the recipe of a baseline checkpoint (its ModelConfig and TrainConfig: data,
epochs, cosine schedule, seed, adapted vision weights, negatives, loss), trained by the
library's own ``model.train.train``; only ``build`` (the network it returns runs the top layers
first) and ``mine_negatives`` (they run once a step for the mining and the training pass) are
wrapped.  The dev set is only scored, never trained on.

It scores, with one scoring function (``model.train.score_samples`` then ``summarise``: that is
``model.train.evaluate``, which `mtcm eval` and benchmarks/freeform/targets.py use), the
baseline checkpoint on the cached last-layer tokens; the same checkpoint behind the top-k path
with MiniLM's own weights (a check: it must match the row above to within float16 rounding);
and the probe's best checkpoint.  Columns as targets.py: people's and templated top-1 on the
same dev targets and their gap, people's source accuracy, and top-1 and source accuracy on the
templated test split.

    python benchmarks/probes/finetune_text.py --k 1 --out /tmp/ft-runs/k1
    python benchmarks/probes/finetune_text.py --k 1 --text-lr 0 ...   # sanity: lr 0 = frozen
    python benchmarks/probes/finetune_text.py --k 1 --out /tmp/ft-runs/k1 --score-only

It also prints, per people's dev and per test instruction, the paired comparison with the
baseline (instructions only one of the two gets right, McNemar's exact p).
"""
from __future__ import annotations

import argparse
import copy
import csv
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
from tqdm import tqdm

import model.train as mt
from model.data import scored_split
from model.encoders import TextEncoder
from model.features import TEXT_BATCH, cache_key
from model.train import encoder_kw, load_checkpoint, load_sets, score_samples, summarise

BASELINE = "runs/v2-ff-e8-ad/best.pt"
SEED_TABLE = "benchmarks/results/freeform-targets-adapted-3seeds.csv"
COLUMNS = ("dev_human", "dev_template", "gap", "dev_human_source", "test_template",
           "test_source")


# --- the cached input of the top k layers -------------------------------------------------------

def layer_inputs(fs, enc: TextEncoder, ks: list[int], cache_dir: Path) -> dict[int, dict]:
    """For each k: per instruction id, MiniLM's hidden states at the input of its top k layers
    (T_i, D), float16, made as FeatureStore._build_text makes the last layer's (each distinct
    text once, in batches of like length, of TEXT_BATCH), cached under the dataset's text key
    and k.  The ks missing from the cache come out of one pass of MiniLM."""
    key = fs.store.keys()["text"]
    path = {k: cache_dir / f"layer-input-k{k}-{cache_key('layer-input', key, k)}.pt" for k in ks}
    out = {k: torch.load(path[k], weights_only=False) for k in ks if path[k].exists()}
    todo = [k for k in ks if k not in out]
    if not todo:
        return out
    records = fs.store.ds.instructions()
    by_text = {r["text"]: {} for r in records}
    texts = [t for _, t in sorted(zip(enc.token_counts(list(by_text)), by_text))]
    L = enc.model.config.num_hidden_layers
    for i in tqdm(range(0, len(texts), TEXT_BATCH), desc=f"MiniLM states for k={todo}, "
                  f"{fs.store.ds.root.name}"):
        chunk = texts[i:i + TEXT_BATCH]
        tok = enc.tokenizer(chunk, padding=True, truncation=True, max_length=enc.max_tokens,
                            return_tensors="pt")
        with torch.no_grad():  # hidden_states[0] is the embeddings, [j] the output of layer j
            states = enc.model(**tok, output_hidden_states=True).hidden_states
        n = tok["attention_mask"].sum(1)
        for k in todo:
            hidden = states[L - k].float()
            for j, t in enumerate(chunk):
                by_text[t][k] = hidden[j, : int(n[j])].numpy().astype(np.float16)
    cache_dir.mkdir(parents=True, exist_ok=True)
    for k in todo:
        out[k] = {r["instruction_id"]: by_text[r["text"]][k] for r in records}
        torch.save(out[k], path[k].with_suffix(".tmp"))
        path[k].with_suffix(".tmp").replace(path[k])
    return out


# --- the trainable top layers and the network around them ---------------------------------------

class TopLayers(nn.Module):
    """A copy of MiniLM's top k BertLayers, run on (B, T, D) zero-padded states with lengths;
    returns (B, T, D), zero beyond each length (the cached tokens' form).

    Their learning rate is ``scale`` times the network's.  ``model.train.train`` builds a single
    Adam over ``model.parameters()`` and sets every group's rate from the schedule each step, so
    the layers are reparametrised instead: each weight is theta0 + scale * delta, with delta the
    parameter Adam sees (zero at the start).  Adam's step does not depend on the gradient's
    scale, so delta moves as far as any other parameter and theta moves ``scale`` times that:
    exactly Adam on theta at scale * lr (eps scaled alike), on the same cosine schedule and
    betas.  theta0 stays frozen in the module (and in the checkpoint).

    No dropout inside them: the one change from the frozen baseline is that the layers learn
    (at lr 0 the run is the baseline's up to float16 rounding), and ``FineTuned.prime`` hands
    the mining pass and the training pass one output.  MiniLM was pretrained with 0.1."""

    def __init__(self, bert, k: int, scale: float):
        super().__init__()
        from transformers.masking_utils import create_bidirectional_mask
        self.mask_fn, self.config = create_bidirectional_mask, bert.config
        self.layers = copy.deepcopy(bert.encoder.layer[len(bert.encoder.layer) - k:]).float()
        for p in self.layers.parameters():
            p.requires_grad_(False)
        for m in self.layers.modules():  # hidden and attention dropout, both nn.Dropout's p
            if isinstance(m, nn.Dropout):
                m.p = 0.0
        self.names = [n for n, _ in self.layers.named_parameters()]
        self.delta = nn.ParameterList([nn.Parameter(torch.zeros_like(p))
                                       for _, p in self.layers.named_parameters()])
        self.scale = scale

    def forward(self, h: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        keep = torch.arange(h.shape[1])[None, :] < lengths[:, None]  # (B, T)
        params = {n: p + self.scale * d for (n, p), d in
                  zip(self.layers.named_parameters(), self.delta)}
        mask = self.mask_fn(config=self.config, inputs_embeds=h, attention_mask=keep.long())
        for i, layer in enumerate(self.layers):
            own = {n.split(".", 1)[1]: v for n, v in params.items() if n.split(".")[0] == str(i)}
            h = torch.func.functional_call(layer, own, (h, mask))
        return h * keep[..., None]


class FineTuned(nn.Module):
    """The MTCM-AB network behind ``TopLayers``: the forward of model.network.MTCMAB with the
    tokens and the negative instructions' tokens first through the top layers."""

    def __init__(self, net, top: TopLayers):
        super().__init__()
        self.net, self.top = net, top
        self.memo = None

    def prime(self, batch) -> None:
        """Before a training step's mining pass (``mine_negatives``, gradient-free): the top
        layers on the batch's tokens, with their graph, which that pass and the step's training
        pass both use: one forward where there were two (the layers' largest cost after their
        backward), the same values (no dropout in them)."""
        self.memo = (batch["tokens"], self.top(batch["tokens"], batch["lengths"]))

    def text(self, tokens, lengths):
        if self.memo is not None and self.memo[0] is tokens:
            out = self.memo[1]
            if torch.is_grad_enabled():  # the training pass: the last use of this graph
                self.memo = None
            return out
        return self.top(tokens, lengths)

    def forward(self, tokens, lengths, f_t, f_c, x_r, owner, keep=None, neg_tokens=None,
                neg_lengths=None, keys=None, candidates=None):
        tokens = self.text(tokens, lengths)
        if neg_tokens is not None:
            neg_tokens = self.top(neg_tokens, neg_lengths)
        return self.net(tokens, lengths, f_t, f_c, x_r, owner, keep, neg_tokens, neg_lengths,
                        keys, candidates)


# --- scoring ------------------------------------------------------------------------------------

def use_text(sets, texts) -> None:
    """Point each FeatureSet's text features at ``texts`` (one dict per set)."""
    for fs, t in zip(sets, texts):
        fs.feats["text"] = t


def score(net, dev, test) -> dict:
    """targets.py's columns, from model.train.evaluate's two halves (what `mtcm eval --json`
    prints), and each people's dev and test instruction's hit for the paired comparison.
    ``dev``, ``test``: (FeatureSets, the samples scored)."""
    ds, ts = score_samples(net, dev[1], dev[0]), score_samples(net, test[1], test[0])
    d, t = summarise(dev[1], ds), summarise(test[1], ts)
    def hits(samples, scored):
        return [top == s.target for s, (_, top, _) in zip(samples, scored)]

    human = [h for s, h in zip(dev[1], hits(dev[1], ds)) if s.instruction["origin"] == "human"]
    nan = float("nan")  # a dev set without people's instructions (the tiny check's)
    same = d["same_targets"] or {"human": nan, "template": nan, "gap": nan}
    people = d["by_origin"].get("human", {"source": nan, "n": 0})
    return {"dev_human": same["human"], "dev_template": same["template"], "gap": same["gap"],
            "dev_human_source": people["source"], "test_template": t["top1"],
            "test_source": t["source"], "dev_human_n": people["n"], "test_n": t["n"],
            "hits_human": human, "hits_test": hits(test[1], ts)}


def paired(a: list[bool], b: list[bool]) -> str:
    """Instructions b gets right and a wrong, the reverse, and McNemar's exact two-sided p."""
    from scipy.stats import binomtest
    gain = sum(y and not x for x, y in zip(a, b))
    loss = sum(x and not y for x, y in zip(a, b))
    p = binomtest(gain, gain + loss).pvalue if gain + loss else 1.0
    return f"{gain} right only with the probe, {loss} only with the baseline, McNemar p = {p:.3f}"


def seed_row(table: Path, run: str) -> dict | None:
    if not table.is_file():
        return None
    with table.open() as f:
        return next((r for r in csv.DictReader(f) if r["run"] == run), None)


# --- main ---------------------------------------------------------------------------------------

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    ap.add_argument("--baseline", default=BASELINE, help="the frozen baseline's checkpoint: its "
                    "recipe is the probe's, and it is scored beside it (default %(default)s)")
    ap.add_argument("--k", type=int, default=1, help="MiniLM's top layers to train; 0 trains "
                    "the frozen baseline recipe as is (default %(default)s)")
    # 3e-5: the middle of BERT fine-tuning's usual 2e-5 to 5e-5.  The network's own 1e-3 is for
    # weights that start from nothing; pretrained layers at that rate forget what MiniLM learnt
    # on a billion sentence pairs within an epoch of 22 k templated instructions.
    ap.add_argument("--text-lr", type=float, default=3e-5, help="peak learning rate of the top "
                    "layers, on the recipe's schedule; 0 keeps them frozen (default %(default)s)")
    ap.add_argument("--train", nargs="+", default=None, help="training datasets (default: the "
                    "baseline's)")
    ap.add_argument("--dev", default="data/freeform-dev-v2", help="free-form dev dataset, all "
                    "splits scored (default %(default)s)")
    ap.add_argument("--test", default="data/tmpl600-v2", help="dataset whose test split is "
                    "scored (default %(default)s)")
    ap.add_argument("--epochs", type=int, default=None, help="epochs (default: the baseline's)")
    ap.add_argument("--seed", type=int, default=None, help="seed (default: the baseline's)")
    ap.add_argument("--out", default="/tmp/ft-runs/probe", help="run folder of the probe's "
                    "checkpoints (default %(default)s)")
    ap.add_argument("--cache-dir", default="/tmp/ft-cache", help="where the layer-input states "
                    "are cached (default %(default)s)")
    ap.add_argument("--also-cache", type=int, nargs="*", default=[], metavar="K", help="cache "
                    "the states for these k too, in the same MiniLM pass (default: none)")
    ap.add_argument("--score-only", action="store_true", help="train nothing: score OUT/best.pt "
                    "of an earlier run with these settings (default: train)")
    ap.add_argument("--cache-only", action="store_true", help="stop once the states are "
                    "cached, before any scoring or training (default: go on)")
    ap.add_argument("--seed-table", default=SEED_TABLE, help="CSV whose row for the baseline's "
                    "run folder the baseline scored here is checked against (default "
                    "%(default)s)")
    ap.add_argument("--csv", type=Path, default=None, help="append the table's rows here "
                    "(default: none)")
    # Beside other work on two cores, two threads wait on each other (model/predictor.py).
    ap.add_argument("--threads", type=int, default=None, help="torch's intra-op threads "
                    "(default: torch's own, one per core)")
    args = ap.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    start = time.perf_counter()
    base, cfg, tcfg, ck = load_checkpoint(args.baseline)
    roots = args.train or ck["datasets"]
    tcfg = replace(tcfg, epochs=args.epochs or tcfg.epochs,
                   seed=tcfg.seed if args.seed is None else args.seed)
    print(f"recipe of {args.baseline}: {tcfg}\ntrain {roots}, k={args.k}, text lr "
          f"{args.text_lr}")
    enc = TextEncoder(tcfg.text_encoder)  # loaded before train() seeds: it draws nothing after
    kw = encoder_kw(tcfg)
    sets = load_sets(roots, tcfg.delta_c, **kw)
    dev = load_sets([args.dev], tcfg.delta_c, **kw)
    if args.test in roots:  # its FeatureSet is the training one (samples keep their index)
        test_sets = sets
        test_s = scored_split(sets[roots.index(args.test):][:1], "test")
    else:
        test_sets = load_sets([args.test], tcfg.delta_c, **kw)
        test_s = scored_split(test_sets, "test")
    test = [sets[roots.index(args.test)]] if args.test in roots else test_sets
    k = max(args.k, 1)  # the check row needs a top-k path even for --k 0
    every = list({id(fs): fs for fs in (*sets, *dev, *test)}.values())
    last = {id(fs): fs.feats["text"] for fs in every}
    ks = sorted({k, *args.also_cache})
    inputs = {id(fs): layer_inputs(fs, enc, ks, Path(args.cache_dir))[k] for fs in every}
    if args.cache_only:
        print(f"states for k={ks} cached in {args.cache_dir}")
        return 0
    text = lambda group, which: [which[id(fs)] for fs in group]  # noqa: E731
    rows = {}

    use_text(dev, text(dev, last)), use_text(test, text(test, last))
    D, T = (dev, scored_split(dev, None)), (test_sets, test_s)
    rows["baseline (frozen, cached last layer)"] = score(base, D, T)
    use_text(dev, text(dev, inputs)), use_text(test, text(test, inputs))
    check = FineTuned(base, TopLayers(enc.model, k, 0.0)).eval()
    rows[f"check: baseline via the top-{k} path, MiniLM's weights"] = score(check, D, T)

    t0 = time.perf_counter()
    if args.k == 0:
        use_text(sets, text(sets, last))
        if not args.score_only:
            mt.train(roots, cfg, tcfg, args.out, sets=sets)
        trained, _, _, run = load_checkpoint(f"{args.out}/best.pt")
        use_text(dev, text(dev, last)), use_text(test, text(test, last))
    else:
        use_text(sets, text(sets, inputs))
        real_build, real_mine = mt.build, mt.mine_negatives
        scale = args.text_lr / tcfg.lr

        def build(c):  # train() calls it after seeding: the network's init is the baseline's
            net, criterion = real_build(c)
            return FineTuned(net, TopLayers(enc.model, k, scale)), criterion

        def mine_negatives(model, criterion, batch, seeds):
            model.prime(batch)
            return real_mine(model, criterion, batch, seeds)

        mt.build, mt.mine_negatives = build, mine_negatives
        try:
            if not args.score_only:
                mt.train(roots, cfg, tcfg, args.out, sets=sets)
            trained, _, _, run = load_checkpoint(f"{args.out}/best.pt")  # the same build
        finally:
            mt.build, mt.mine_negatives = real_build, real_mine
        drift = torch.stack([(scale * d).norm() / p.norm() for (_, p), d in
                             zip(trained.top.layers.named_parameters(), trained.top.delta)])
        print(f"top layers' relative weight change |theta - theta0| / |theta0|: mean "
              f"{drift.mean():.2e}, max {drift.max():.2e}")
    train_s = time.perf_counter() - t0
    name = (f"probe: top {args.k} MiniLM layer{'s' * (args.k > 1)} trained, text lr "
            f"{args.text_lr:g}" if args.k else "probe: frozen (k=0), the baseline recipe retrained")
    rows[name] = score(trained.eval(), D, T)

    curve = " ".join(f"{h['val_top1']:.4f}" for h in run["history"])
    print(f"\nval top-1 per epoch: {curve}  (best {run['best']:.4f}, epoch {run['epoch'] + 1})")
    trained_for = "none (--score-only)" if args.score_only else f"{train_s / 60:.1f} min"
    print(f"training {trained_for}, whole script {(time.perf_counter() - start) / 60:.1f}"
          f" min; seed {tcfg.seed}, {tcfg.epochs} epochs; dev {args.dev} (people's "
          f"instructions: {rows[name]['dev_human_n']}), test split of {args.test} "
          f"({rows[name]['test_n']})\n")
    print("| recipe | people's dev | templated dev | gap | people's source | test top-1 | "
          "test source |\n|---|---|---|---|---|---|---|")
    for r, v in rows.items():
        print(f"| {r} | " + " | ".join(f"{100 * v[c]:.1f}" for c in COLUMNS) + " |")
    b = rows["baseline (frozen, cached last layer)"]
    seen = seed_row(Path(args.seed_table), str(Path(args.baseline).parent))
    if seen:
        worst = max(abs(b[c] - float(seen[c])) for c in COLUMNS)
        print(f"\nbaseline here against {args.seed_table}'s row for {seen['run']}: largest "
              f"difference {100 * worst:.2f} points ({'matches' if worst < 1e-9 else 'DIFFERS'})")
    p = rows[name]
    print("probe - baseline, points: " + ", ".join(f"{c} {100 * (p[c] - b[c]):+.1f}"
                                                   for c in COLUMNS))
    print(f"paired, people's dev instructions ({len(p['hits_human'])}): "
          f"{paired(b['hits_human'], p['hits_human'])}")
    print(f"paired, test instructions ({len(p['hits_test'])}): "
          f"{paired(b['hits_test'], p['hits_test'])}")
    if args.csv:
        new = not args.csv.is_file()
        with args.csv.open("a", newline="") as f:
            w = csv.DictWriter(f, ["recipe", "k", "text_lr", "seed", *COLUMNS])
            if new:
                w.writeheader()
            for r, v in rows.items():
                w.writerow({"recipe": r, "k": args.k, "text_lr": args.text_lr,
                            "seed": tcfg.seed, **{c: v[c] for c in COLUMNS}})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
