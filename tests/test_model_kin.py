"""The kin comparison (model/kin.py), J_kin and J_cmp: its labels against a hand-built scene
and the generator's resolver, its shapes, that it learns "the rightmost of a kind" which no
single candidate shows, the mined sub-batch, and its settings."""
from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from model.config import ModelConfig
from model.data import Sample, collate, comparison_holds, like_objects
from model.kin import KinComparison
from model.network import build
from model.train import forward, mine_negatives, seed_everything
from scenegen.language.frames import Frame, resolve
from scenegen.language.graph import SceneGraph
from tests.test_model_landmark_relation import row_scene


def test_labels_on_a_row_of_cups():
    """Cups at x = 0, 0.2, 0.3 in box tl, a ball at 0.1, a black cup at -0.5 in box tr."""
    scene = row_scene()
    left = {"category": "cup", "source": "tl", "position": "leftmost"}
    s = Sample(0, {"frame": left}, scene, 0, 0)
    assert like_objects(s) == [True, False, True, True, False]
    # o4 would be leftmost among the tl cups (it lies left of them all), wherever it lies
    assert comparison_holds(s) == [True, False, False, False, True]
    scene["objects"][2]["size"] = "small"
    small = Sample(0, {"frame": {"category": "cup", "size": "small"}}, scene, 2, 0)
    assert like_objects(small) == [True, False, True, True, True]  # a size: its kind anywhere
    assert comparison_holds(small) == [False, False, True, False, False]
    both = Sample(0, {"frame": {**left, "size": "medium"}}, scene, 0, 0)
    assert comparison_holds(both) == [True, False, False, False, True]
    plain = Sample(0, {"frame": {"category": "cup", "color": "red"}}, scene, 0, 0)
    assert like_objects(plain) == [True, False, False, False, False]
    assert comparison_holds(plain) == [True] * 5
    assert like_objects(Sample(0, {}, scene, 0, 0)) is None  # no frame: nothing to teach
    assert comparison_holds(Sample(0, {}, scene, 0, 0)) is None


def test_like_and_holds_together_are_the_resolver(sets):
    """On a generated dataset, for every templated frame: the like objects that hold the
    comparison are exactly what the resolver fits (in the target's place, for a position), so
    the target is among them; collate carries the labels."""
    seen = []
    for s in sets[0].samples(None):
        frame = Frame.from_dict(s.instruction["frame"])
        graph = SceneGraph(s.scene)
        target = s.scene["objects"][s.target]["object_id"]
        fits = {i for i in resolve(frame, graph)
                if not frame.position or i == target or graph.same_place(i, target)}
        both = [a and b for a, b in zip(like_objects(s), comparison_holds(s))]
        assert both == [o["object_id"] in fits for o in s.scene["objects"]], \
            s.instruction["text"]
        assert both[s.target]
        if frame.position or frame.size:
            seen.append(s)
    assert seen
    batch = collate(seen[:6], sets, kin=True)
    assert batch["like"].tolist() == sum((like_objects(s) for s in seen[:6]), [])
    assert batch["compare"].tolist() == sum((comparison_holds(s) for s in seen[:6]), [])
    assert bool(batch["compare_known"].all())
    assert batch["compare_position"].tolist() == sum(
        ([bool(s.instruction["frame"].get("position"))] * len(s.scene["objects"])
         for s in seen[:6]), [])
    assert "like" not in collate(seen[:6], sets)  # only training asks for them


def test_shapes_and_the_bonus_is_bounded():
    head = KinComparison(text_dim=12, embed_dim=8)
    owner = torch.tensor([0, 0, 0, 1, 2, 2])  # sample 1 has a lone candidate
    keys = F.normalize(torch.randn(6, 8), dim=1)
    tokens, lengths = torch.randn(3, 5, 12), torch.tensor([5, 2, 3])
    logit, member = head(keys, torch.rand(6, 4), owner, tokens, lengths)
    assert logit.shape == member.shape == (6,)
    tail = tokens.clone()
    tail[1, 2:] = 7.0  # past its length: no effect
    assert torch.allclose(head(keys, torch.rand(6, 4), owner, tail, lengths)[1], member,
                          atol=1e-6)
    bonus = head.bonus(logit)
    assert bool((bonus > 0).all() and (bonus < F.softplus(head.alpha)).all())


def test_j_kin_and_j_cmp_teach_the_rightmost_of_a_kind():
    """Objects of 4 kinds at random places, 2 to 3 of the named kind; the instruction names
    the kind and "leftmost" or "rightmost".  Whether a candidate holds depends on where the
    others of its kind lie, which no candidate shows alone; trained on J_kin + J_cmp the
    comparison gets the like objects right on held-out images (a constant guess: about
    half), and the membership finds the kind."""
    g = torch.Generator().manual_seed(0)
    kinds, n, B = 4, 6, 64
    torch.manual_seed(0)
    head = KinComparison(text_dim=kinds + 2, embed_dim=kinds, hidden=32)
    _, loss = build(ModelConfig(kin_comparison=1.0))
    owner = torch.arange(B).repeat_interleave(n)
    known, two = torch.ones(B * n, dtype=torch.bool), torch.full((B,), 2)

    def task():
        kind = torch.randint(1, kinds, (B, n), generator=g)
        kind[:, :2] = 0
        kind[:, 2] = torch.where(torch.rand(B, generator=g) < 0.5, 0, kind[:, 2])
        kind = torch.gather(kind, 1, torch.argsort(torch.rand(B, n, generator=g), dim=1))
        like = kind == 0
        right = torch.randint(0, 2, (B,), generator=g)
        x = torch.rand(B, n, generator=g)
        signed = torch.where(right[:, None] == 1, x, -x)
        best = signed.masked_fill(~like, -9).max(1, keepdim=True).values  # (B, 1)
        holds = signed >= best  # extreme among the like objects and itself, wherever it lies
        box = torch.stack([x, torch.rand(B, n, generator=g), torch.full((B, n), 0.1),
                           torch.full((B, n), 0.1)], 2)
        words = torch.zeros(B, 2, kinds + 2)  # the kind, then the position word
        words[:, 0, 0] = 1.0
        words[torch.arange(B), 1, kinds + right] = 1.0
        keys = F.one_hot(kind, kinds).float().reshape(B * n, kinds)
        return keys, box.reshape(B * n, 4), words, holds.reshape(-1), like.reshape(-1)

    opt = torch.optim.Adam(head.parameters(), 3e-3)
    for _ in range(400):
        keys, box, words, holds, like = task()
        logit, member = head(keys, box, owner, words, two)
        out = {"score": torch.zeros(B * n), "compare_logit": logit, "kin_logit": member}
        labels = (like, holds, known, known)  # every frame has a position
        value = loss.loss_kin(out, labels) + loss.loss_cmp(out, labels)
        opt.zero_grad()
        value.backward()
        opt.step()
    keys, box, words, holds, like = task()
    with torch.no_grad():
        logit, member = head(keys, box, owner, words, two)
    right = float(((logit > 0) == holds)[like].float().mean())
    assert right > 0.9, right
    assert float(((member > 0) == like).float().mean()) > 0.95


def test_positions_weigh_more_and_a_split_batch_adds_up():
    """J_cmp weighs a position frame's candidates position_weight times; summed over two
    processes with the global count it equals the whole batch's; J_kin is unweighted."""
    _, loss = build(ModelConfig(kin_comparison=1.0))
    gen = torch.Generator().manual_seed(0)
    logit = torch.randn(12, generator=gen)
    holds = torch.rand(12, generator=gen) > 0.5
    known = torch.tensor([1] * 3 + [0] * 3 + [1] * 6, dtype=torch.bool)
    positioned = torch.tensor([0] * 9 + [1] * 3, dtype=torch.bool)
    out = {"score": logit, "compare_logit": logit, "kin_logit": logit}
    bce = F.binary_cross_entropy_with_logits(logit, holds.float(), reduction="none")
    weight = torch.where(positioned, loss.position_weight, 1.0)
    whole = loss.loss_cmp(out, (holds, holds, known, positioned))
    assert torch.isclose(whole, (bce * weight)[known].sum() / known.sum())
    assert torch.isclose(loss.loss_kin(out, (holds, holds, known, positioned)), bce[known].mean())
    parts = sum(loss.loss_cmp({k: v[c] for k, v in out.items()},
                              (holds[c], holds[c], known[c], positioned[c]), 9)
                for c in (slice(0, 6), slice(6, 12)))
    assert torch.isclose(parts, whole)


def test_the_mined_sub_batch_scores_as_the_full_batch(sets):
    seed_everything(0)
    b = collate(sets[0].samples("train")[:8], sets, kin=True)
    model, crit = build(ModelConfig(kin_comparison=1.0))
    model.eval()
    keep, small, pairs, keys = mine_negatives(model, crit, b, list(range(8)))
    with torch.no_grad():
        full = forward(model, b)
        cut = forward(model, b, keep, keys)
        assert torch.allclose(full["score"][keep], cut["score"], atol=1e-6)
        assert torch.allclose(full["compare_logit"], cut["compare_logit"], atol=1e-6)
        with pytest.raises(ValueError, match="needs keys"):
            forward(model, b, keep)
        losses = crit(cut, small["owner"], None, small["source"], pairs=pairs,
                      comparisons=(b["like"], b["compare"], b["compare_known"],
                                   b["compare_position"]))
    assert losses["kin"] > 0 and losses["cmp"] > 0


def test_settings_reach_the_run_and_bad_ones_are_refused(tiny, tmp_path, capsys):
    from model.cli import main as mtcm
    from model.train import load_checkpoint
    with pytest.raises(ValueError, match="must be >= 0"):
        ModelConfig(kin_comparison=-1.0)
    with pytest.raises(ValueError, match="must be >= 0"):
        ModelConfig(kin_position_weight=-1.0)
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "r"), "--epochs", "1",
                 "--batch-size", "4", "--kin-comparison", "1", "--kin-position-weight", "2",
                 "--quiet"]) == 0
    model, cfg, _, ck = load_checkpoint(tmp_path / "r" / "best.pt")
    assert cfg.kin_comparison == 1.0 and model.kin is not None
    assert cfg.kin_position_weight == 2.0 and build(cfg)[1].position_weight == 2.0
    assert ck["history"][0]["loss_kin"] > 0 and ck["history"][0]["loss_cmp"] > 0
    assert mtcm(["eval", str(tmp_path / "r" / "best.pt"), str(tiny), "--split", "val"]) == 0
    from model.predictor import Predictor
    from scenegen.dataset import Dataset
    ds = Dataset(tiny)
    scene = ds.scenes()[0]
    out = Predictor.from_checkpoint(tmp_path / "r" / "best.pt").predict(
        ds.image_path(scene), [o["bbox"] for o in scene["objects"]], "the leftmost cup")
    M = len(scene["objects"])
    for p in (out["attention"]["kin"], out["comparison"]):  # a probability per candidate
        assert p.shape == (M,) and 0 <= p.min() and p.max() <= 1
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "c"), "--epochs", "1",
                 "--kin-comparison", "-1", "--quiet"]) == 2
    assert "must be >= 0" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_explain_draws_the_described_kind(tiny, tmp_path):
    """The membership's offset pushed to either end: every candidate boxed in cyan, or none,
    and the caption counts them."""
    import numpy as np
    from PIL import Image
    from model.cli import main as mtcm
    from model.explain import KIN, explain
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "r"), "--epochs", "1",
                 "--batch-size", "4", "--kin-comparison", "1", "--quiet"]) == 0
    ck = torch.load(tmp_path / "r" / "best.pt", weights_only=False)
    cyan = {}
    for offset in (-50.0, 50.0):
        ck["model"]["kin.offset"] = torch.tensor(offset)
        torch.save(ck, tmp_path / f"{offset}.pt")
        pics = explain(tmp_path / f"{offset}.pt", tiny, tmp_path / str(offset), split="val", n=2)
        cyan[offset] = [int((np.asarray(Image.open(p).convert("RGB")) == KIN).all(-1).sum())
                        for p in pics]
    assert cyan[-50.0] == [0, 0] and min(cyan[50.0]) > 100, cyan
