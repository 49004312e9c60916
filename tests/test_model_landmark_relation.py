"""The landmark relation (model/relations.py) and J_rel: its labels against the scene graph, its
shapes, that J_rel and J_lm teach it a relation no single candidate shows, that the mined
sub-batch scores as the full batch, J_rel's exactness under a split batch, and its settings."""
from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from model.config import ModelConfig
from model.data import Sample, collate, excluded, landmarks, relation_holds
from model.network import build
from model.relations import LandmarkRelation, padded
from model.train import forward, mine_negatives, seed_everything
from scenegen.language.frames import Frame, resolve
from scenegen.language.graph import SceneGraph


def row_scene():
    """Four objects in a row on one box's floor (x in metres), a fifth in another box."""
    objs = [{"object_id": f"o{i}", "category": c, "color": col, "size": "medium",
             "source_id": src, "position": [x, 0.0, 0.0], "extent": [0.04, 0.04, 0.04]}
            for i, (c, col, src, x) in enumerate([("cup", "red", "tl", 0.0),
                                                  ("ball", "blue", "tl", 0.1),
                                                  ("cup", "green", "tl", 0.2),
                                                  ("cup", "white", "tl", 0.3),
                                                  ("cup", "black", "tr", -0.5)])]
    return {"objects": objs, "sources": [{"source_id": "tl"}, {"source_id": "tr"}],
            "layout": "boxes"}


def test_relation_holds_is_the_scene_graphs_predicate():
    scene = row_scene()
    left = {"category": "cup", "relation": "left_of", "landmarks": [{"category": "ball"}]}
    # o0 is left of the ball; o4 is further left, but in another box: relations stay in one place
    assert relation_holds(Sample(0, {"frame": left}, scene, 0, 0)) == [True] + [False] * 4
    right = {**left, "relation": "right_of"}
    assert relation_holds(Sample(0, {"frame": right}, scene, 2, 0)) == [False, False,
                                                                         True, True, False]
    between = {"category": "ball", "relation": "between",
               "landmarks": [{"category": "cup", "color": "red"},
                             {"category": "cup", "color": "green"}]}
    assert relation_holds(Sample(0, {"frame": between}, scene, 1, 0)) == [False, True,
                                                                           False, False, False]
    assert relation_holds(Sample(0, {"frame": {"category": "cup"}}, scene, 0, 0)) == [True] * 5
    assert relation_holds(Sample(0, {}, scene, 0, 0)) is None  # no frame: nothing to teach


def test_a_negation_is_the_relation_not_to_be_what_it_excludes():
    """With ``negations``, "the cup that is not red" names the red cups as landmarks and every
    other candidate holds; a negation with a relation keeps the relation's labels; without
    ``negations`` nothing changes."""
    scene = row_scene()
    frame = {"category": "cup", "not_color": "red", "destination": "tr"}
    s = Sample(0, {"frame": frame}, scene, 2, 0)
    assert excluded(s) == [True, False, False, False, False]
    assert landmarks(s, True) == [True, False, False, False, False]
    assert relation_holds(s, True) == [False, True, True, True, True]
    assert landmarks(s) == [False] * 5 and relation_holds(s) == [True] * 5
    left = {"category": "cup", "not_color": "black", "relation": "left_of",
            "landmarks": [{"category": "ball"}]}
    r = Sample(0, {"frame": left}, scene, 0, 0)
    assert relation_holds(r, True) == relation_holds(r) == [True] + [False] * 4
    assert landmarks(r, True) == landmarks(r) == [False, True, False, False, False]


def test_every_templated_negation_excludes_what_its_target_is_not(sets):
    """On a generated dataset: the target holds its negation, the objects of its kind in the
    excluded colour do not, and collate carries these labels."""
    seen = []
    for s in sets[0].samples(None):
        frame = s.instruction["frame"]
        if not frame.get("not_color") or frame.get("relation"):
            continue
        holds = relation_holds(s, True)
        assert holds[s.target], s.instruction["text"]
        assert [not h for h in holds] == [o["category"] == frame["category"] and
                                          o["color"] == frame["not_color"]
                                          for o in s.scene["objects"]]
        seen.append(s)
    assert seen
    batch = collate(seen[:6], sets, negations=True)  # what training's J_lm and J_rel see
    assert batch["landmark"].tolist() == sum((landmarks(s, True) for s in seen[:6]), [])
    assert batch["holds"].tolist() == sum((relation_holds(s, True) for s in seen[:6]), [])


def fit_toy(head, task, steps: int, B: int, n: int):
    """Trains ``head`` on J_rel + J_lm over fresh draws of ``task`` (keys, box, words, holds,
    marked), two-token instructions; returns a held-out draw and the head's logit and look."""
    _, loss = build(ModelConfig(landmark_relation=1.0, landmark_attention=1.0))
    opt = torch.optim.Adam(head.parameters(), 3e-3)
    owner = torch.arange(B).repeat_interleave(n)
    known, two = torch.ones(B * n, dtype=torch.bool), torch.full((B,), 2)
    for _ in range(steps):
        keys, box, words, holds, mark = task()
        logit, look = head(keys, box, owner, words, two)
        out = {"score": torch.zeros(B * n), "relation_logit": logit, "landmark_logp": look}
        value = loss.loss_rel(out, (holds, known)) + loss.loss_lm(out, (owner, mark))
        opt.zero_grad()
        value.backward()
        opt.step()
    keys, box, words, holds, mark = task()
    with torch.no_grad():
        logit, look = head(keys, box, owner, words, two)
    return holds, mark, logit, look


@pytest.mark.parametrize("self_match", [True, False])
def test_the_own_cosine_lets_the_relation_learn_not_to_be_the_landmark(self_match):
    """Objects of 4 kinds; the instruction names a kind to exclude (one object of it per
    image).  What fails is being that object, which no geometry relative to the others shows:
    with its own cosine to the query the relation learns it, without it the excluded object
    is missed (the logit says "holds" for nearly every candidate, as most do)."""
    g = torch.Generator().manual_seed(2)
    kinds, n, B = 4, 6, 64
    torch.manual_seed(0)
    head = LandmarkRelation(text_dim=kinds + 1, embed_dim=kinds, hidden=32, self_match=self_match)

    def task():
        kind = torch.randint(1, kinds, (B, n), generator=g)
        kind[:, 0] = 0
        kind = torch.gather(kind, 1, torch.argsort(torch.rand(B, n, generator=g), dim=1))
        out = kind == 0  # the one object of the excluded kind
        words = torch.zeros(B, 2, kinds + 1)  # "not", then the excluded kind
        words[:, 0, kinds] = 1.0
        words[:, 1, 0] = 1.0
        box = torch.cat([torch.rand(B, n, 2, generator=g), torch.full((B, n, 2), 0.1)], 2)
        keys = F.one_hot(kind, kinds).float().reshape(B * n, kinds)
        return keys, box.reshape(B * n, 4), words, ~out.reshape(-1), out.reshape(-1)

    _, out, logit, _ = fit_toy(head, task, 300, B, n)
    caught = float((logit[out] < 0).float().mean())  # the excluded object fails the relation
    kept = float((logit[~out] > 0).float().mean())
    if self_match:
        assert caught > 0.9 and kept > 0.9, (caught, kept)
    else:
        assert caught < 0.5, caught


def test_every_templated_target_holds_its_relation(sets):
    """On a generated dataset the frame resolves to the target, so the target must hold; and
    J_rel's labels are those of the generator's resolver restricted to the relation."""
    seen = 0
    for s in sets[0].samples(None):
        frame = s.instruction["frame"]
        if not frame.get("relation"):
            continue
        holds = relation_holds(s)
        assert holds[s.target], s.instruction["text"]
        fits = resolve(Frame.from_dict({"category": s.scene["objects"][s.target]["category"],
                                        "relation": frame["relation"],
                                        "landmarks": frame["landmarks"]}),
                       SceneGraph(s.scene))
        same_kind = [o["category"] == s.scene["objects"][s.target]["category"]
                     for o in s.scene["objects"]]
        assert [h and k for h, k in zip(holds, same_kind)] == \
            [o["object_id"] in fits for o in s.scene["objects"]]
        seen += 1
    assert seen > 0


def test_shapes_and_the_look_is_a_distribution_over_each_image():
    head = LandmarkRelation(text_dim=12, embed_dim=8)
    owner = torch.tensor([0, 0, 0, 1, 2, 2])  # sample 1 has a lone candidate
    keys = F.normalize(torch.randn(6, 8), dim=1)
    tokens, lengths = torch.randn(3, 5, 12), torch.tensor([5, 2, 3])
    landmark, relation = head.read(tokens, lengths)
    assert landmark.shape == relation.shape == (3, 2 * 64)
    tail = tokens.clone()
    tail[1, 2:] = 7.0  # past its length: no effect
    assert torch.allclose(head.read(tail, lengths)[0], landmark, atol=1e-6)
    logit, look = head(keys, torch.rand(6, 4), owner, tokens, lengths)
    assert logit.shape == look.shape == (6,)
    mass = torch.zeros(3).index_add_(0, owner, look.exp())
    assert torch.allclose(mass, torch.ones(3), atol=1e-6)
    bonus = head.bonus(logit)
    assert bool((bonus > 0).all() and (bonus < F.softplus(head.alpha)).all())


def test_j_rel_and_j_lm_teach_a_relation_no_single_candidate_shows():
    """Objects of 4 kinds at random places; the instruction names a landmark kind (one object
    of it per image) and left or right.  Which candidates hold depends on where the landmark
    is, so no per-candidate feature tells; trained on J_rel + J_lm the relation logit gets it
    right on held-out images (a constant guess gets about half)."""
    g = torch.Generator().manual_seed(0)
    kinds, n, B = 4, 6, 64
    head = LandmarkRelation(text_dim=kinds + 2, embed_dim=kinds, hidden=32)

    def task():
        kind = torch.randint(1, kinds, (B, n), generator=g)
        kind[:, 1] = 0  # object 1 is the landmark, the only one of its kind
        perm = torch.argsort(torch.rand(B, n, generator=g), dim=1)
        kind = torch.gather(kind, 1, perm)
        mark = kind == 0
        right = torch.randint(0, 2, (B,), generator=g)
        box = torch.cat([torch.rand(B, n, 2, generator=g), torch.full((B, n, 2), 0.1)], 2)
        lx = (box[..., 0] * mark).sum(1, keepdim=True)  # (B, 1) the landmark's x
        holds = torch.where(right[:, None] == 1, box[..., 0] > lx, box[..., 0] < lx) & ~mark
        words = torch.zeros(B, 2, kinds + 2)  # two tokens: the landmark's kind, the relation
        words[:, 0, 0] = 1.0
        words[torch.arange(B), 1, kinds + right] = 1.0
        keys = F.one_hot(kind, kinds).float().reshape(B * n, kinds)
        return keys, box.reshape(B * n, 4), words, holds.reshape(-1), mark.reshape(-1)

    holds, mark, logit, look = fit_toy(head, task, 400, B, n)
    right = ((logit > 0) == holds)[~mark].float().mean()
    assert float(right) > 0.9, float(right)
    assert float(look.exp()[mark].mean()) > 0.8  # and the query found the landmark


def test_the_mined_sub_batch_scores_as_the_full_batch(sets):
    """Training scores the kept candidates with the mining pass's v as keys; in eval mode that
    must give exactly the full batch's scores on them.  Without keys a cut batch is refused."""
    seed_everything(0)
    b = collate(sets[0].samples("train")[:8], sets)
    model, crit = build(ModelConfig(landmark_relation=1.0))
    model.eval()
    keep, _, _, keys = mine_negatives(model, crit, b, list(range(8)))
    with torch.no_grad():
        full = forward(model, b)
        cut = forward(model, b, keep, keys)
        assert torch.allclose(full["score"][keep], cut["score"], atol=1e-6)
        assert torch.allclose(full["relation_logit"], cut["relation_logit"], atol=1e-6)
        with pytest.raises(ValueError, match="needs keys"):
            forward(model, b, keep)


def test_rel_split_over_processes_adds_up_to_the_whole_batch():
    _, loss = build(ModelConfig(landmark_relation=1.0))
    gen = torch.Generator().manual_seed(0)
    logit = torch.randn(12, generator=gen)
    holds = torch.rand(12, generator=gen) > 0.5
    known = torch.tensor([1] * 3 + [0] * 3 + [1] * 6, dtype=torch.bool)  # 3 | 6 per process
    whole = loss.loss_rel({"score": logit, "relation_logit": logit}, (holds, known))
    world = 2

    def ddp(count):
        terms = []
        for c in (slice(0, 6), slice(6, 12)):  # two samples of 3 candidates each per process
            out = {"score": logit[c], "relation_logit": logit[c]}
            terms.append(loss.loss_rel(out, (holds[c], known[c]), count) * (2 * world / 4))
        return sum(terms) / world

    assert torch.isclose(ddp(9 * 2 / 4), whole)
    assert not torch.isclose(ddp(None), whole)
    assert float(loss.loss_rel({"score": logit}, (holds, known))) == 0.0  # no head


def test_settings_reach_the_run_and_bad_ones_are_refused(tiny, tmp_path, capsys):
    from model.cli import main as mtcm
    from model.explain import explain
    from model.train import load_checkpoint
    with pytest.raises(ValueError, match="choose one"):
        ModelConfig(relation_head=True, landmark_relation=1.0)
    with pytest.raises(ValueError, match="must be >= 0"):
        ModelConfig(landmark_relation=-1.0)
    with pytest.raises(ValueError, match="negation_relation .* needs landmark_relation"):
        ModelConfig(negation_relation=True)
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "r"), "--epochs", "1",
                 "--batch-size", "4", "--landmark-relation", "1", "--landmark-attention", "0.5",
                 "--negation-relation", "--quiet"]) == 0
    model, cfg, _, ck = load_checkpoint(tmp_path / "r" / "best.pt")
    assert cfg.landmark_relation == 1.0 and model.landmark_relation is not None
    assert cfg.negation_relation and model.landmark_relation.self_match
    assert ck["history"][0]["loss_rel"] > 0 and ck["history"][0]["loss_lm"] > 0
    assert mtcm(["eval", str(tmp_path / "r" / "best.pt"), str(tiny), "--split", "val"]) == 0
    from model.predictor import Predictor
    from scenegen.dataset import Dataset
    ds = Dataset(tiny)
    scene = ds.scenes()[0]
    out = Predictor.from_checkpoint(tmp_path / "r" / "best.pt").predict(
        ds.image_path(scene), [o["bbox"] for o in scene["objects"]], "the cup left of the ball")
    look = out["attention"]["landmark"]  # where the landmark query looks: a probability each
    assert look.shape == (len(scene["objects"]),) and abs(float(look.sum()) - 1) < 1e-5
    assert out["relation"].shape == look.shape
    assert 0 <= out["relation"].min() and out["relation"].max() <= 1
    pics = explain(tmp_path / "r" / "best.pt", tiny, tmp_path / "pics", split=None, n=40)
    assert len(pics) == 40
    import numpy as np
    from PIL import Image
    tags = {i["instruction_id"]: i["tags"] for i in ds.instructions()}
    drawn = {p.stem: bool((np.asarray(Image.open(p).convert("RGB")) == (255, 150, 0))
                          .all(-1).any()) for p in pics}
    # the landmark query's box is drawn, in orange, where the words name a landmark
    assert drawn == {k: "landmark" in tags[k] for k in drawn}
    assert 0 < sum(drawn.values()) < len(drawn)
    from model.explain import _may_name_landmark
    assert _may_name_landmark({"origin": "human", "tags": []})  # a person's words: unknown
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "b"), "--epochs", "1",
                 "--landmark-relation", "1", "--relation-head", "--quiet"]) == 2
    assert "choose one" in capsys.readouterr().err
    assert mtcm(["train", str(tiny), "--out", str(tmp_path / "c"), "--epochs", "1",
                 "--negation-relation", "--quiet"]) == 2
    assert "needs landmark_relation" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_padded_puts_each_sample_in_its_row():
    B, N, pos = padded(torch.tensor([0, 0, 1, 2, 2, 2]))
    assert (B, N) == (3, 3) and pos.tolist() == [0, 1, 0, 0, 1, 2]
