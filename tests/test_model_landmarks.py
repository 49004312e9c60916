"""J_lm: the relation head's landmark query shown the objects a templated instruction names as
its landmarks.  Which candidates are marked, the term's value against a hand computation, that it
teaches the query to find a landmark, its exactness when a batch is split over processes, and
its settings through the config and the CLI."""
from __future__ import annotations

import math

import pytest
import torch

from model.config import ModelConfig
from model.data import Sample, landmarks
from model.network import RelationHead, build


def sample(frame, target=0):
    objs = [{"category": "duck", "color": "orange"}, {"category": "book", "color": "black"},
            {"category": "book", "color": "green"}, {"category": "duck", "color": "orange"}]
    return Sample(0, {"frame": frame}, {"objects": objs}, target, 0)


def test_landmarks_are_the_named_objects_other_than_the_target():
    black_book = {"landmarks": [{"category": "book", "color": "black"}]}
    assert landmarks(sample(black_book)) == [False, True, False, False]
    any_book = {"landmarks": [{"category": "book"}]}  # no colour named: either book
    assert landmarks(sample(any_book)) == [False, True, True, False]
    # "the duck next to the orange duck": the target is a duck of that kind, never its own landmark
    duck = {"landmarks": [{"category": "duck", "color": "orange"}]}
    assert landmarks(sample(duck, target=3)) == [True, False, False, False]
    between = {"landmarks": [{"category": "book", "color": "green"}, {"category": "duck"}]}
    assert landmarks(sample(between)) == [False, False, True, True]
    assert landmarks(sample(None)) == landmarks(sample({"category": "duck"})) == [False] * 4


def out_of(logp, score=None):
    return {"landmark_logp": logp, "score": torch.zeros(len(logp)) if score is None else score}


def test_lm_is_minus_log_the_mass_on_the_landmarks():
    _, loss = build(ModelConfig(relation_head=True, landmark_attention=1.0))
    owner = torch.tensor([0, 0, 0, 1, 1, 2, 2])
    p = torch.tensor([0.5, 0.3, 0.2, 0.9, 0.1, 0.6, 0.4])
    marked = torch.tensor([False, True, True, False, False, True, False])  # sample 1 names none
    value = loss.loss_lm(out_of(p.log()), (owner, marked))
    assert math.isclose(float(value), -(math.log(0.3 + 0.2) + math.log(0.6)) / 2, rel_tol=1e-6)
    none = torch.zeros(7, dtype=torch.bool)
    assert float(loss.loss_lm(out_of(p.log()), (owner, none))) == 0.0
    assert float(loss.loss_lm({"score": torch.zeros(7)}, (owner, marked))) == 0.0  # no head
    assert build(ModelConfig(relation_head=True))[1].weights["lm"] == 0.0  # off by default


def test_lm_split_over_processes_adds_up_to_the_whole_batch():
    """As J_lsrc (test_model_source.py): a share's mean is rescaled to the global count of
    samples that name a landmark; each share's own mean gives another loss on this split."""
    _, loss = build(ModelConfig(relation_head=True, landmark_attention=1.0))
    owner = torch.arange(4).repeat_interleave(3)  # 4 samples of 3 candidates
    logp = torch.log_softmax(torch.randn(4, 3, generator=torch.Generator().manual_seed(0)), 1)
    marked = torch.tensor([0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1], dtype=torch.bool)  # 1 | 2 named
    whole = loss.loss_lm(out_of(logp.reshape(-1)), (owner, marked))
    named, world = 3, 2

    def ddp(count):
        terms = []
        for h in (slice(0, 2), slice(2, 4)):  # samples of each process
            c = slice(3 * h.start, 3 * h.stop)
            part = loss.loss_lm(out_of(logp[h].reshape(-1)), (owner[c] - h.start, marked[c]),
                                count(2))
            terms.append(part * (2 * world / 4))
        return sum(terms) / world

    assert torch.isclose(ddp(lambda n: named * n / 4), whole)
    assert not torch.isclose(ddp(lambda n: None), whole)


def test_lm_teaches_the_landmark_query_to_find_the_landmark():
    """Objects of 4 kinds; the instruction names the landmark's kind.  Trained on J_lm alone, the
    query puts its mass on the object of that kind (chance: 1 in 6)."""
    g = torch.Generator().manual_seed(0)
    kinds, n, B = 4, 6, 64
    head = RelationHead(kinds, 13, kinds, key_dim=16, hidden=32)
    _, loss = build(ModelConfig(relation_head=True, landmark_attention=1.0))
    opt = torch.optim.Adam(head.parameters(), 1e-2)
    owner = torch.arange(B).repeat_interleave(n)

    def task():
        kind = torch.randint(0, kinds, (B, n), generator=g)
        named = kind[:, 0]  # object 0 is the target; the landmark is of the named kind
        lang = torch.nn.functional.one_hot(named, kinds).float()
        f_t = torch.nn.functional.one_hot(kind, kinds).float().reshape(B * n, kinds)
        marked = (kind == named[:, None]) & (torch.arange(n) > 0)
        return f_t, torch.rand(B * n, 13, generator=g), lang, marked.reshape(-1)

    for _ in range(150):
        f_t, x_r, lang, marked = task()
        _, logp = head(f_t, x_r, owner, lang)
        value = loss.loss_lm(out_of(logp), (owner, marked))
        opt.zero_grad()
        value.backward()
        opt.step()
    f_t, x_r, lang, marked = task()
    with torch.no_grad():
        _, logp = head(f_t, x_r, owner, lang)
    top = logp.view(B, n)[:, 1:].argmax(1) + 1  # the query's favourite other than the target
    has = marked.view(B, n).any(1)
    hit = marked.view(B, n)[torch.arange(B), top][has].float().mean()
    assert float(hit) > 0.9, float(hit)


def test_landmark_attention_needs_the_relation_head_and_reaches_the_run(tiny, tmp_path, capsys):
    from model.cli import main as mtcm
    from model.train import load_checkpoint
    with pytest.raises(ValueError, match="needs relation_head"):
        ModelConfig(landmark_attention=1.0)
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "r"), "--epochs", "1",
                 "--batch-size", "4", "--relation-head", "--landmark-attention", "0.5",
                 "--quiet"]) == 0
    _, cfg, _, ck = load_checkpoint(tmp_path / "r" / "best.pt")
    assert cfg.landmark_attention == 0.5 and ck["history"][0]["loss_lm"] > 0
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "b"), "--epochs", "1",
                 "--landmark-attention", "1", "--quiet"]) == 2
    assert "needs relation_head (--relation-head)" in capsys.readouterr().err


def test_a_relation_head_from_before_relation_language_loads_as_it_was_trained(tmp_path):
    """Relation heads written before the setting read l; such a checkpoint has no
    relation_language and must load with "l", whose query weights have l's width."""
    from dataclasses import asdict

    from model.config import TrainConfig
    from model.train import load_checkpoint
    old = ModelConfig(relation_head=True, relation_language="l")
    model, _ = build(old)
    config = old.to_dict()
    del config["relation_language"]  # as written before the setting existed
    torch.save({"model": model.state_dict(), "config": config, "train": asdict(TrainConfig())},
               tmp_path / "old.pt")
    loaded, cfg, _, _ = load_checkpoint(tmp_path / "old.pt")
    assert cfg.relation_language == "l"
    assert loaded.relation.query.in_features == old.embed_dim
    assert build(ModelConfig(relation_head=True))[0].relation.query.in_features == \
        build(ModelConfig())[0].lab.dim  # new heads read LAB's output
    with pytest.raises(ValueError, match="relation_language must be o_l or l"):
        ModelConfig(relation_language="words")


def test_lm_trains_the_relation_head_and_leaves_lab_alone():
    """The head reads LAB's output without its gradient: J_lm must not pull LAB off the target."""
    model, loss = build(ModelConfig(relation_head=True, landmark_attention=1.0))
    g = torch.Generator().manual_seed(0)
    cfg, owner = ModelConfig(), torch.tensor([0, 0, 0, 1, 1])
    out = model(torch.randn(2, 6, cfg.text_dim, generator=g), torch.tensor([6, 4]),
                torch.randn(5, cfg.target_dim, generator=g),
                torch.randn(5, cfg.context_channels, 8, 8, generator=g),
                torch.rand(5, cfg.relation_dim, generator=g), owner)
    marked = torch.tensor([False, True, False, False, True])
    loss.loss_lm(out, (owner, marked)).backward()
    assert model.relation.query.weight.grad.abs().sum() > 0
    assert all(p.grad is None for p in model.lab.parameters())
