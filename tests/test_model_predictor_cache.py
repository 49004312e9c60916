"""The Predictor's scene cache: the network's language-free part (``MTCMAB.encode_candidates``)
computed once per scene must give what the whole forward gives, and a second instruction about
the same scene must reuse it, while another image, other boxes or other sources must not."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch
from PIL import Image

import model.predictor as predictor_module
from model.config import ModelConfig, TrainConfig
from model.network import build
from model.predictor import Predictor
from scenegen.dataset import Dataset

RELATION_HEAD = dict(relation_head=True, landmark_attention=1.0)
# The landmark relation and the kin comparison: every optional output of predict.
EVERY_OUTPUT = dict(landmark_relation=1.0, landmark_attention=1.0, kin_comparison=1.0,
                    negation_relation=True)


def network(**kw):
    torch.manual_seed(0)
    model, _ = build(ModelConfig(**kw))
    for m in model.modules():  # running statistics that are not the identity: eval mode counts
        if isinstance(m, torch.nn.BatchNorm1d):
            m.running_mean.normal_(0, 0.1)
            m.running_var.uniform_(0.5, 2.0)
    return model.eval()


def predictor(**kw) -> Predictor:
    return Predictor(network(**EVERY_OUTPUT), ModelConfig(**EVERY_OUTPUT), TrainConfig(), **kw)


def same_answer(a: dict, b: dict, atol: float) -> None:
    assert [r["index"] for r in a["ranking"]] == [r["index"] for r in b["ranking"]]
    assert (a["target"], a["source"]) == (b["target"], b["source"])
    np.testing.assert_allclose([r["score"] for r in a["ranking"]],
                               [r["score"] for r in b["ranking"]], rtol=0, atol=atol)
    assert a["attention"].keys() == b["attention"].keys() >= {"landmark", "kin"}
    for key in ("context", "language", "landmark", "kin"):
        np.testing.assert_allclose(a["attention"][key], b["attention"][key], rtol=0, atol=atol)
    for key in ("relation", "comparison"):
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=atol)


@pytest.mark.parametrize("kw", [{}, {"variant": "mtcm"}, RELATION_HEAD, EVERY_OUTPUT])
def test_candidates_computed_beforehand_give_the_whole_forward(kw):
    model, cfg = network(**kw), ModelConfig(**kw)
    torch.manual_seed(1)
    M, T = 13, 9
    f_t, x_r = torch.randn(M, cfg.target_dim), torch.rand(M, cfg.relation_dim)
    f_c = torch.randn(M, cfg.context_channels, cfg.context_size, cfg.context_size)
    tokens, lengths = torch.randn(2, T, cfg.text_dim), torch.tensor([T, 6])
    owner = torch.tensor([0] * 6 + [1] * 7)
    with torch.no_grad():
        whole = model(tokens, lengths, f_t, f_c, x_r, owner)
        cand = model.encode_candidates(f_t, f_c, x_r)
        cached = model(tokens, lengths, f_t, None, x_r, owner, candidates=cand)
    assert whole.keys() == cached.keys()
    for key in whole:
        torch.testing.assert_close(cached[key], whole[key], rtol=0, atol=1e-6, msg=key)
    model.train()
    with pytest.raises(ValueError, match="only in eval mode"):
        model(tokens, lengths, f_t, f_c, x_r, owner, candidates=cand)


@pytest.fixture(scope="module")
def pair():
    """The default Predictor and the path before the cache: the whole network on every call,
    on torch's own thread count."""
    return predictor(), predictor(candidate_cache=False, threads=None)


def test_the_cached_path_ranks_and_scores_as_the_whole_forward(tiny, pair):
    fast, whole = pair
    ds = Dataset(tiny)
    for scene in ds.scenes()[:2]:
        boxes = [o["bbox"] for o in scene["objects"]]
        texts = [i["text"] for i in ds.instructions() if i["scene_id"] == scene["scene_id"]][:3]
        for text in texts:
            for image in (ds.image_path(scene), Image.open(ds.image_path(scene))):
                a, b = fast.predict(image, boxes, text), whole.predict(image, boxes, text)
                same_answer(a, b, atol=1e-5)
    assert all("candidates" in e for e in fast._scene_cache.values())
    assert not any("candidates" in e for e in whole._scene_cache.values())


def test_a_second_instruction_on_the_same_scene_reuses_the_cache(tiny, tmp_path, monkeypatch):
    p = predictor()
    calls = {"features": 0, "candidates": 0}

    def counted(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapper

    monkeypatch.setattr(p.vision, "target_features", counted("features", p.vision.target_features))
    monkeypatch.setattr(p.model, "encode_candidates",
                        counted("candidates", p.model.encode_candidates))
    ds = Dataset(tiny)
    one, two = ds.scenes()[:2]
    boxes = [o["bbox"] for o in one["objects"]]
    frame = tmp_path / "frame.png"
    shutil.copy(ds.image_path(one), frame)
    threads = torch.get_num_threads()

    first = p.predict(frame, boxes, "bring me the red cup")
    assert calls == {"features": 1, "candidates": 1}
    first["attention"]["context"][:] = -1  # the caller's copy, not the cache's
    again = p.predict(frame, boxes, "the blue ball in the top left box")
    assert calls == {"features": 1, "candidates": 1}
    assert again["attention"]["context"].min() >= 0
    assert torch.get_num_threads() == threads
    pil = Image.open(ds.image_path(one))
    p.predict(pil, boxes, "the green block")
    p.predict(pil, boxes, "the yellow bottle")
    assert calls == {"features": 2, "candidates": 2}  # keyed by its pixels, once

    p.predict(frame, boxes[:-1], "the green block")  # other boxes: another scene
    assert calls == {"features": 3, "candidates": 3}
    # Other sources: x_r depends on them, so the quadrants' entry must not serve.
    sources = one["sources"]
    p.predict(frame, boxes, "the green block", sources=sources)
    assert calls == {"features": 4, "candidates": 4}
    fresh = predictor().predict(frame, boxes, "the green block", sources=sources)
    same_answer(p.predict(frame, boxes, "the green block", sources=sources), fresh, atol=1e-6)
    assert calls == {"features": 4, "candidates": 4}

    shutil.copy(ds.image_path(two), frame)  # the camera wrote a new frame at the same path
    new = p.predict(frame, boxes, "the green block")
    assert calls == {"features": 5, "candidates": 5}
    same_answer(new, p.predict(ds.image_path(two), boxes, "the green block"), atol=1e-6)

    monkeypatch.setattr(predictor_module, "CACHED_SCENES", 2)
    p.predict(ds.image_path(one), boxes[:3], "the green block")
    assert len(p._scene_cache) == 2
