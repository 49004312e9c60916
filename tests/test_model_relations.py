"""What the perception branch adds beyond the paper's independent candidate scores: the colour
histogram and letterboxed crops behind f_t, and the relation head over the other candidates."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

from model.config import ModelConfig
from model.encoders import COLOUR_LEVELS, VisionEncoder, colour_histogram
from model.network import RelationHead, build


def test_colour_histogram_reads_the_centre_of_the_box():
    img = Image.new("RGB", (40, 40), (0, 0, 255))  # blue tray floor around ...
    img.paste((255, 0, 0), (10, 10, 30, 30))  # ... a red object filling the central half
    h = colour_histogram(img)
    assert h.shape == (COLOUR_LEVELS ** 3,)
    red = (COLOUR_LEVELS - 1) * COLOUR_LEVELS ** 2
    assert int(np.argmax(h)) == red and h[red] == 1.0  # the border is not counted
    assert np.isclose((h ** 2).sum(), 1.0)
    tiny = colour_histogram(Image.new("RGB", (1, 1), (255, 255, 255)))  # degenerate box
    assert np.isclose((tiny ** 2).sum(), 1.0)


def test_letterbox_keeps_the_aspect_ratio():
    enc = VisionEncoder()
    tall = Image.new("RGB", (20, 80), (255, 0, 0))
    box = np.asarray(enc._letterbox(tall, 160))
    assert box.shape == (160, 160, 3)
    red = (box[..., 0] > 200) & (box[..., 1] < 50)
    cols = np.nonzero(red.any(axis=0))[0]
    assert red[:, 80].all() and len(cols) == 40  # 20 x 80 -> 40 x 160, centred
    assert not red[:, :60].any() and not red[:, 100:].any()
    assert enc.target_features([tall, tall.rotate(90, expand=True)]).shape == (2, 1280 + 64)


def scene_batch(seed=0, counts=(5, 1, 4), dim=8, rel=13):
    g = torch.Generator().manual_seed(seed)
    owner = torch.cat([torch.full((n,), b) for b, n in enumerate(counts)])
    M = len(owner)
    return (torch.randn(M, dim, generator=g), torch.rand(M, rel, generator=g), owner,
            torch.randn(len(counts), 16, generator=g))


def test_relation_head_looks_only_at_its_own_image():
    head = RelationHead(8, 13, 16)
    f_t, x_r, owner, lang = scene_batch()
    head.requires_grad_(False)
    base, _ = head(f_t, x_r, owner, lang)
    assert base.shape == (len(owner),) and float(base.abs().max()) < 1  # tanh-bounded
    moved = x_r.clone()
    moved[owner == 2] = torch.rand(int((owner == 2).sum()), 13)
    after, _ = head(f_t, moved, owner, lang)
    assert torch.equal(base[owner != 2], after[owner != 2])
    assert not torch.allclose(base[owner == 2], after[owner == 2])
    # A candidate alone in its image has no others to relate to: its geometry is all zeros.
    lone = torch.nonzero(owner == 1).item()
    expect = torch.tanh(head.out(torch.cat([torch.zeros(2 * head.GEOM), lang[1]])))
    assert torch.allclose(base[lone], expect.squeeze())


def test_kept_candidates_score_as_in_the_full_batch():
    model, _ = build(ModelConfig(relation_head=True))
    model.eval()
    f_t, x_r, owner, _ = scene_batch(dim=1344, rel=ModelConfig().relation_dim)
    tokens, lengths = torch.randn(3, 7, 384), torch.tensor([7, 4, 6])
    f_c = torch.randn(len(owner), 112, 8, 8)
    keep = torch.tensor([0, 3, 5, 6, 9])
    with torch.no_grad():
        full = model(tokens, lengths, f_t, f_c, x_r, owner)["score"]
        cut = model(tokens, lengths, f_t, f_c, x_r, owner, keep)["score"]
    assert torch.allclose(full[keep], cut, atol=1e-6)


def test_relation_head_learns_what_one_candidate_cannot_tell():
    """Target = the object nearest to a landmark whose kind the instruction names.  Scored one
    at a time, a candidate cannot know where the landmark is; the head must find it."""
    g = torch.Generator().manual_seed(0)
    kinds, n, B = 4, 6, 64

    def task():
        kind = torch.randint(0, kinds, (B, n), generator=g)
        land = torch.randint(0, n, (B,), generator=g)
        named = torch.randint(0, kinds, (B,), generator=g)
        kind[kind == named[:, None]] = (named[:, None].expand(B, n)[kind == named[:, None]] + 1) % kinds
        kind[torch.arange(B), land] = named  # the landmark is the only object of its kind
        xy = torch.rand(B, n, 2, generator=g)
        d = (xy - xy[torch.arange(B), land][:, None]).norm(dim=-1)
        d[torch.arange(B), land] = 9
        target = d.argmin(1)
        f_t = torch.nn.functional.one_hot(kind, kinds).float().reshape(B * n, kinds)
        x_r = torch.cat([xy, torch.full((B, n, 2), 0.05)], -1).reshape(B * n, 4)
        lang = torch.nn.functional.one_hot(named, kinds).float()
        return f_t, torch.cat([x_r, torch.zeros(B * n, 9)], 1), lang, target

    head = RelationHead(kinds, 13, kinds, key_dim=16, hidden=32)
    opt = torch.optim.Adam(head.parameters(), 1e-2)
    owner = torch.arange(B).repeat_interleave(n)
    for _ in range(300):
        f_t, x_r, lang, target = task()
        logits = head(f_t, x_r, owner, lang)[0].view(B, n) * 10
        loss = torch.nn.functional.cross_entropy(logits, target)
        opt.zero_grad()
        loss.backward()
        opt.step()
    f_t, x_r, lang, target = task()
    with torch.no_grad():
        acc = float((head(f_t, x_r, owner, lang)[0].view(B, n).argmax(1) == target).float().mean())
    assert acc > 0.8, acc  # chance is 1 / 5


def test_cli_refuses_bad_adam_betas(capsys):
    from model.cli import main
    for bad in ("1,2", "0.9", "a,b"):
        with pytest.raises(SystemExit) as e:
            main(["train", "nowhere", "--out", "x", "--betas", bad])
        assert e.value.code == 2
        assert "--betas" in capsys.readouterr().err


def test_a_checkpoint_from_a_newer_version_is_refused_by_name(tmp_path, capsys):
    from model.cli import main
    from model.config import TrainConfig
    from dataclasses import asdict
    model, _ = build(ModelConfig())
    path = tmp_path / "future.pt"
    torch.save({"model": model.state_dict(), "config": ModelConfig().to_dict(),
                "train": {**asdict(TrainConfig()), "warp_drive": True}}, path)
    assert main(["eval", str(path), str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "warp_drive" in err and "TrainConfig" in err


def test_relation_vector_ends_with_the_source_that_holds_the_candidate():
    from model.features import N_SOURCE_SLOTS, relation_vector
    boxes = [{"source_id": s, "bbox": b} for s, b in {
        "tl": [0, 0, 50, 50], "tr": [50, 0, 50, 50], "bl": [0, 50, 50, 50],
        "br": [50, 50, 50, 50]}.items()]
    objs = [{"object_id": "o0", "source_id": "br", "bbox": [60, 60, 10, 10]},
            {"object_id": "o1", "source_id": "tl", "bbox": [5, 5, 10, 20]}]
    scene = {"width": 100, "height": 100, "objects": objs, "sources": boxes}
    x = np.stack([relation_vector(scene, o) for o in objs])
    assert x.shape == (2, ModelConfig().relation_dim) == (2, 13 + N_SOURCE_SLOTS)
    assert x[0, 13:].tolist() == [0, 0, 0, 1, 0, 0, 0, 0, 0]  # br
    assert x[1, 13:].tolist() == [1, 0, 0, 0, 0, 0, 0, 0, 0]  # tl
    room = {"width": 100, "height": 100, "sources": [
        {"source_id": "shelf0", "bbox": [60, 10, 30, 60]},
        {"source_id": "table0", "bbox": [5, 40, 40, 50]}],
        "objects": [{"object_id": "o0", "source_id": "shelf0", "bbox": [70, 20, 5, 5]}]}
    assert int(np.argmax(relation_vector(room, room["objects"][0])[13:])) == 5  # 2nd from left
