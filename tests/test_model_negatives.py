"""J_p's second term as the paper writes it: the instruction of another object k of the same
image against the target i, f(g1(k), g2(i)), with k's instruction drawn per sample."""
from __future__ import annotations

import pytest
import torch

from model.config import ModelConfig, TrainConfig
from model.data import collate, collate_negatives, negative_instructions
from model.network import build
from model.train import forward, load_checkpoint, seed_everything, train


def test_negative_instructions_name_another_object_of_the_same_image(sets):
    samples = sets[0].samples("train")
    by_id = {s.instruction["instruction_id"]: s.instruction for s in samples}
    assert sum(bool(s.negatives) for s in samples) > 0.9 * len(samples)
    for s in samples:
        for nid in s.negatives:
            other = by_id[nid]  # same split: only train instructions are offered
            assert other["scene_id"] == s.instruction["scene_id"]
            assert other["target_id"] != s.instruction["target_id"]
            assert s.instruction["target_id"] not in other["matches"]


def test_an_ambiguous_instruction_that_fits_the_target_is_no_negative():
    r = {"instruction_id": "a", "target_id": "o1", "matches": ["o1"]}
    cup = {"instruction_id": "b", "target_id": "o2", "matches": ["o1", "o2"]}  # "the cup"
    ball = {"instruction_id": "c", "target_id": "o3", "matches": ["o3"]}
    same = {"instruction_id": "d", "target_id": "o1", "matches": ["o1"]}
    assert negative_instructions(r, [r, cup, ball, same]) == ("c",)
    assert negative_instructions(r, [r, {"instruction_id": "e", "target_id": "o4"}]) == ("e",)


def test_drawn_negative_is_embedded_like_the_instruction_itself(sets):
    """l_neg of a sample is exactly what the network makes of that instruction as a query,
    the draw follows the sample's seed only, and samples without a negative are flagged."""
    seed_everything(0)
    samples = sets[0].samples("train")[:6]
    model, _ = build(ModelConfig())
    model.eval()
    batch = collate(samples, sets)
    neg = collate_negatives(samples, sets, [11, 12, 13, 14, 15, 16])
    again = collate_negatives(samples[2:4], sets, [13, 14])
    assert torch.equal(neg["neg_tokens"][2:4, : again["neg_tokens"].shape[1]],
                       again["neg_tokens"])  # independent of the rest of the batch
    with torch.no_grad():
        out = forward(model, {**batch, **neg})
    by_id = {s.instruction["instruction_id"]: s for s in sets[0].samples("train")}
    for b, s in enumerate(samples):
        assert s.negatives  # every sample of the tiny set has one
        lone = collate([by_id[i] for i in s.negatives], sets)
        with torch.no_grad():
            l_all = forward(model, lone)["l"]  # (n, E): each negative as a query
        assert torch.isclose(l_all, out["l_neg"][b], atol=1e-5).all(dim=1).any()
    assert bool(neg["neg_has"].all())
    alone = samples[0].__class__(**{**samples[0].__dict__, "negatives": ()})
    assert not bool(collate_negatives([alone], sets, [0])["neg_has"][0])


def test_jp_instruction_term_and_its_fallback():
    _, crit = build(ModelConfig())
    B, E = 3, 4
    v = torch.eye(E)[:B]  # target visual embeddings (B, E); one candidate per sample here
    pos = torch.arange(B)
    has = torch.zeros(B)  # no candidate negatives: only the instruction term can fire
    out = {"score": torch.ones(B), "v": v, "l": v.clone(), "l_neg": v.clone()}
    neg_has = torch.tensor([True, True, False])
    # k's instruction as close to the target as i's own: the margin on the two flagged samples
    assert torch.isclose(crit.loss_p(out, pos, pos, pos, has, neg_has),
                         torch.tensor(2 * crit.margin / B))
    out["l_neg"] = -v  # far away: nothing to learn
    assert float(crit.loss_p(out, pos, pos, pos, has, neg_has)) == 0.0
    _, old = build(ModelConfig(negative_k="candidate"))  # the earlier form ignores l_neg
    out["l_neg"] = v.clone()
    assert float(old.loss_p(out, pos, pos, pos, has, neg_has)) == 0.0
    with pytest.raises(ValueError, match="negative_k must be one of"):
        build(ModelConfig(negative_k="random"))


def test_training_with_instruction_negatives_is_seeded(tiny, tmp_path):
    tcfg = TrainConfig(epochs=1, batch_size=4, seed=3)
    runs = [train([tiny], ModelConfig(), tcfg, tmp_path / f"r{i}", progress=False)
            for i in range(2)]
    assert runs[0]["history"] == runs[1]["history"]
    from model.cli import main as mtcm
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "c"), "--epochs", "1", "--seed", "3",
                 "--batch-size", "4", "--negative-k", "candidate", "--quiet"]) == 0
    _, cfg, _, ck = load_checkpoint(tmp_path / "c" / "last.pt")
    assert cfg.negative_k == "candidate"
    assert ck["history"][0]["loss_p"] != runs[0]["history"][0]["loss_p"]
    assert load_checkpoint(tmp_path / "r0" / "best.pt")[1].negative_k == "instruction"
