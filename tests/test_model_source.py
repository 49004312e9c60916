"""J_lsrc: the source from the instruction alone."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from model.config import ModelConfig
from model.features import N_SOURCE_SLOTS
from model.network import build


def scene(counts=(4, 3), seed=0):
    """Random features for two images; x_r ends with a one-hot source slot per candidate."""
    g = torch.Generator().manual_seed(seed)
    cfg = ModelConfig()
    owner = torch.cat([torch.full((n,), b) for b, n in enumerate(counts)])
    M = len(owner)
    x_r = torch.rand(M, cfg.relation_dim, generator=g)
    slots = torch.randint(0, N_SOURCE_SLOTS, (M,), generator=g)
    x_r[:, -N_SOURCE_SLOTS:] = torch.nn.functional.one_hot(slots, N_SOURCE_SLOTS).float()
    return {"tokens": torch.randn(len(counts), 7, cfg.text_dim, generator=g),
            "lengths": torch.tensor([7, 5][: len(counts)]),
            "f_t": torch.randn(M, cfg.target_dim, generator=g),
            "f_c": torch.randn(M, cfg.context_channels, 8, 8, generator=g),
            "x_r": x_r, "owner": owner, "slots": slots}


def run(model, b, **kw):
    b = {**b, **kw}
    with torch.no_grad():
        return model(b["tokens"], b["lengths"], b["f_t"], b["f_c"], b["x_r"], b["owner"])


def test_language_source_reads_the_instruction_and_nothing_else():
    model, _ = build(ModelConfig(language_source=1.0))
    model.eval()
    b = scene()
    out = run(model, b)
    assert out["lang_source_logits"].shape == (2, N_SOURCE_SLOTS)
    moved = run(model, b, f_t=torch.randn_like(b["f_t"]), x_r=torch.rand_like(b["x_r"]))
    assert torch.equal(out["lang_source_logits"], moved["lang_source_logits"])
    other = run(model, b, tokens=torch.randn_like(b["tokens"]))
    assert not torch.allclose(out["lang_source_logits"], other["lang_source_logits"])
    paper = build(ModelConfig(language_source=0.0))[0].eval()  # the paper's five terms
    assert "lang_source_logits" not in run(paper, b)


def test_lsrc_term_is_weighted_and_absent_without_the_head():
    b = scene()
    source = torch.tensor([2, 1])
    pairs = (torch.tensor([0, 4]), torch.tensor([1, 5]), torch.tensor([2, 6]),
             torch.tensor([True, True]))
    model, loss = build(ModelConfig(language_source=0.5))
    model.eval()
    out = run(model, b)
    terms = loss(out, b["owner"], None, source, pairs=pairs)
    expect = torch.nn.functional.cross_entropy(out["lang_source_logits"], source)
    assert torch.isclose(terms["lsrc"], expect) and terms["lsrc"] > 0
    rest = sum(loss.weights[k] * terms[k] for k in ("p", "l", "t", "c", "src"))
    assert torch.isclose(terms["total"], rest + 0.5 * expect)
    paper, paper_loss = build(ModelConfig(language_source=0.0))
    terms = paper_loss(run(paper.eval(), b), b["owner"], None, source, pairs=pairs)
    assert terms["lsrc"] == 0


def test_lsrc_leaves_furniture_out():
    """A furniture slot is a left-to-right rank that the instruction cannot tell."""
    b = scene()
    pairs = (torch.tensor([0, 4]), torch.tensor([1, 5]), torch.tensor([2, 6]),
             torch.tensor([True, True]))
    model, loss = build(ModelConfig(language_source=1.0))
    out = run(model.eval(), b)
    mixed = loss(out, b["owner"], None, torch.tensor([2, 5]), pairs=pairs)["lsrc"]
    box_only = torch.nn.functional.cross_entropy(out["lang_source_logits"][:1], torch.tensor([2]))
    assert torch.isclose(mixed, box_only)
    rooms = loss(out, b["owner"], None, torch.tensor([4, 6]), pairs=pairs)
    assert rooms["lsrc"] == 0 and torch.isfinite(rooms["total"])


def test_lsrc_split_over_processes_adds_up_to_the_whole_batch():
    """Under DDP each process takes its share of a batch and the gradients are averaged, with
    every term scaled by the share's size (train).  Box samples need not split evenly, so each
    share's mean is rescaled to the global box count; without it, this split gives another loss."""
    _, loss = build(ModelConfig(language_source=1.0))
    gen = torch.Generator().manual_seed(0)
    logits = torch.randn(8, N_SOURCE_SLOTS, generator=gen)
    source = torch.tensor([0, 4, 5, 6, 1, 2, 3, 0])  # 1 box sample in the first half, 4 in the second
    whole = loss.loss_lsrc({"lang_source_logits": logits, "score": logits[:, 0]}, source)
    boxes, world = int((source < 4).sum()), 2

    def ddp(box_count):
        terms = [loss.loss_lsrc({"lang_source_logits": logits[h], "score": logits[h, 0]},
                                source[h], box_count(h)) * (len(h) * world / 8)
                 for h in (torch.arange(0, 4), torch.arange(4, 8))]
        return sum(terms) / world  # what DDP's gradient average amounts to

    assert torch.isclose(ddp(lambda h: boxes * len(h) / 8), whole)
    assert not torch.isclose(ddp(lambda h: None), whole)  # each share's own mean


def test_cli_passes_the_source_options(tiny, tmp_path, capsys):
    from model.cli import main as mtcm
    from model.train import load_checkpoint
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "r"), "--epochs", "1",
                 "--batch-size", "4", "--language-source", "0.3", "--quiet"]) == 0
    _, cfg, _, ck = load_checkpoint(tmp_path / "r" / "best.pt")
    assert cfg.language_source == 0.3 and ck["history"][0]["loss_lsrc"] > 0
    with pytest.raises(SystemExit) as e:
        mtcm(["train", str(tiny), "--out", str(tmp_path / "b"), "--language-source", "much"])
    assert e.value.code == 2 and "--language-source" in capsys.readouterr().err


def test_a_checkpoint_from_before_lsrc_loads_without_the_head(tiny, tmp_path):
    from model.config import TrainConfig
    from model.train import load_checkpoint, train
    train([tiny], ModelConfig(language_source=1.0), TrainConfig(epochs=1, batch_size=4),
          tmp_path / "r", progress=False)
    ck = torch.load(tmp_path / "r" / "best.pt", weights_only=False)
    del ck["config"]["language_source"]  # as written before the setting existed
    ck["model"] = {k: v for k, v in ck["model"].items() if not k.startswith("lang_source.")}
    torch.save(ck, tmp_path / "old.pt")
    model, cfg, _, _ = load_checkpoint(tmp_path / "old.pt")
    assert cfg.language_source == 0.0 and model.lang_source is None


def test_summary_says_which_named_attribute_the_choice_missed(sets):
    from model.train import NAMED, summarise
    samples = [s for s in sets[0].samples(None) if len(s.scene["objects"]) > 1]
    perfect = summarise(samples, [([], s.target, s.source) for s in samples])
    assert perfect["top1"] == 1.0 and perfect["by_named"]["category"]["n"] == len(samples)
    assert all(v["shared"] == 1.0 for v in perfect["by_named"].values())
    picks = [(s.target + 1) % len(s.scene["objects"]) for s in samples]  # always another object
    wrong = summarise(samples, [([], p, s.source) for s, p in zip(samples, picks)])
    assert wrong["top1"] == 0.0
    for key, attr in NAMED.items():
        named = [(s, p) for s, p in zip(samples, picks) if s.instruction["frame"].get(key)]
        if not named:
            assert key not in wrong["by_named"]
            continue
        objs = lambda s, i: s.scene["objects"][i]  # noqa: E731
        expect = np.mean([objs(s, p)[attr] == objs(s, s.target)[attr] for s, p in named])
        assert wrong["by_named"][key] == {"n": len(named), "shared": pytest.approx(expect)}
    assert wrong["by_named"]["category"]["shared"] < 1.0  # the picks are not all lookalikes
