"""MTCM-AB: branch shapes, attention, losses, overfitting, determinism, checkpoints, caches,
and the CLI end to end.  Real encoders (MiniLM, EfficientNet-Lite0) on a few real scenes."""
from __future__ import annotations

import json
import shutil
import statistics

import numpy as np
import pytest
import torch

from model.config import ModelConfig, TrainConfig
from model.data import collate
from model.features import FeatureStore
from model.network import LAB, NCAB, TAB, build
from model.train import evaluate, forward, load_checkpoint, seed_everything, train
from scenegen.dataset import Dataset, validate_dataset


def batch_of(sets, n=6, split="train"):
    return collate(sets[0].samples(split)[:n], sets)


def test_branch_shapes(sets):
    b = batch_of(sets)
    B, M = len(b["target"]), len(b["owner"])
    cfg = ModelConfig()
    o_l, a_l = LAB(384, 32, 2, 4, True)(b["tokens"], b["lengths"])
    assert o_l.shape == a_l.shape == (B, 2 * 2 * 32)
    D = b["f_t"].shape[1]
    assert D == ModelConfig().target_dim == 1280 + 64  # pooled CNN features + colour histogram
    o_t, a_t = TAB(D, 64, True)(b["f_t"])
    assert o_t.shape == a_t.shape == (M, D)
    o_c, a_c = NCAB(112, 16, True)(b["f_c"])
    assert o_c.shape == (M, 16) and a_c.shape == (M, 8, 8)
    model, _ = build(cfg)
    out = forward(model, b)
    assert out["score"].shape == (M,) and out["source_logits"].shape == (M, 9)
    assert out["v"].shape == (M, cfg.embed_dim) and out["l"].shape == (B, cfg.embed_dim)


def test_collate_gathers_each_candidates_own_features(tiny):
    """collate gathers from stacked tables and keeps each sample's rows and labels: every
    candidate must still get its own dataset's features, in scene order, also after a
    dataset's features are replaced (perception_ceiling.py swaps in label features)."""
    from model.train import load_sets
    sets = load_sets([tiny, tiny], 50, progress=False)
    a, b = sets[0].samples("train")[:3], sets[1].samples("train")[3:6]
    collate(a + b, sets)  # fills the tables and the samples' memos
    sets[1].feats["target"] = {k: v * 2 for k, v in sets[1].feats["target"].items()}
    batch = collate(a + b, sets, kin=True)
    expect_t, expect_c = [], []
    for s in a + b:
        for o in s.scene["objects"]:
            key = (s.scene["scene_id"], o["object_id"])
            expect_t.append(torch.from_numpy(sets[s.dataset].feats["target"][key]).float())
            expect_c.append(torch.from_numpy(sets[s.dataset].feats["context"][key]).float())
    assert torch.equal(batch["f_t"], torch.stack(expect_t))
    assert torch.equal(batch["f_c"], torch.stack(expect_c)) and batch["f_c"].is_contiguous()
    n_a = sum(len(s.scene["objects"]) for s in a)
    assert not torch.equal(batch["f_t"][n_a:], collate(a + b, [sets[0], sets[0]])["f_t"][n_a:])
    assert batch["owner"].tolist() == [i for i, s in enumerate(a + b)
                                       for _ in s.scene["objects"]]
    assert len(batch["like"]) == len(batch["owner"])


def test_feature_sets_keep_each_object_kind_once_as_its_stacked_table(tiny):
    """The per-key arrays loaded from the cache and the stacked table held each object kind
    twice (0.82 GB a protocol worker); each key now reads a view of its table's row, the
    cached values unchanged."""
    from model.data import OBJECT_KINDS, Rows
    from model.train import load_sets
    fs = load_sets([tiny], 50, progress=False)[0]
    keys = fs.store.keys()
    for kind in OBJECT_KINDS:
        index, table = fs.table(kind)
        rows = fs.feats[kind]
        assert isinstance(rows, Rows) and rows.table is table and len(rows) == len(table)
        stored = (torch.load(fs.store.cache_dir / f"{kind}-{keys[kind]}.pt", weights_only=False)
                  if kind in keys else fs.store.load()[kind])
        assert set(rows) == set(stored) and len(stored) > 10
        for key, value in stored.items():
            assert np.shares_memory(rows[key], table.numpy())
            assert rows[key].dtype == value.dtype and np.array_equal(rows[key], value)


def test_attention_in_unit_range_and_masks_features(sets):
    b = batch_of(sets)
    tab = TAB(b["f_t"].shape[1], 64, True)
    o_t, a_t = tab(b["f_t"])
    assert 0 <= float(a_t.min()) and float(a_t.max()) <= 1
    assert torch.allclose(o_t, a_t * b["f_t"])
    with torch.no_grad():  # an attention that says "nothing here" removes the features
        tab.att.weight.zero_()
        tab.att.bias.fill_(-50)
    o_t, _ = tab(b["f_t"])
    assert float(o_t.abs().max()) < 1e-12
    lab = LAB(384, 32, 2, 4, True)
    o_l, a_l = lab(b["tokens"], b["lengths"])
    assert 0 <= float(a_l.min()) and float(a_l.max()) <= 1
    ncab = NCAB(112, 16, True)
    with torch.no_grad():
        ncab.att.weight.zero_()
        ncab.att.bias.fill_(-50)
        ncab.c4.bias.zero_()
    o_c, a_c = ncab(b["f_c"])
    assert float(a_c.max()) < 1e-12 and float(o_c.abs().max()) < 1e-9
    off = NCAB(112, 16, False)(b["f_c"])[1]
    assert torch.equal(off, torch.ones_like(off))  # the MTCM baseline: no attention at all


def test_losses_and_same_image_negatives(sets):
    seed_everything(0)
    b = batch_of(sets, 8)
    model, crit = build(ModelConfig())
    out = forward(model, b)
    losses = crit(out, b["owner"], b["target"], b["source"])
    assert set(losses) == {"p", "l", "t", "c", "src", "lsrc", "total"}
    assert all(float(v) >= 0 for v in losses.values())
    pos, j, k, has = crit.negatives(out["score"], b["owner"], b["target"])
    assert torch.equal(b["owner"][pos], b["owner"][j]) and torch.equal(b["owner"][pos], b["owner"][k])
    assert bool(((pos != j) | ~has).all()) and bool(((pos != k) | ~has).all())
    # A perfectly separated batch has a zero triplet term.
    out2 = dict(out, score=torch.where(torch.isin(torch.arange(len(b["owner"])), pos), 1.0, -1.0))
    assert float(crit.loss_p(out2, pos, j, k, has.float())) == 0.0
    _, crit_mtcm = build(ModelConfig(variant="mtcm"))
    assert crit_mtcm.weights["l"] == crit_mtcm.weights["t"] == crit_mtcm.weights["c"] == 0
    assert build(ModelConfig(variant="lab+tab"))[1].weights == {"c": 0.0, "t": 1.0, "l": 1.0,
                                                                "p": 1.0, "src": 0.1,
                                                                "lsrc": 1.0, "lm": 0.0,
                                                                "rel": 0.0, "kin": 0.0,
                                                                "cmp": 0.0}


def test_mined_sub_batch_gives_the_full_batch_loss(sets):
    """Training cuts each batch to target + mined negatives; in eval mode (no dropout, fixed
    batch-norm statistics) that must leave every loss term exactly as on the full batch."""
    from model.train import mine_negatives
    seed_everything(0)
    b = batch_of(sets, 8)
    model, crit = build(ModelConfig())
    model.eval()
    seeds = list(range(8))
    keep, small, pairs, keys = mine_negatives(model, crit, b, seeds)
    pos, j, k, has = pairs
    assert len(small["owner"]) <= 3 * 8 < len(b["owner"])
    assert torch.equal(small["owner"][pos], torch.arange(8))  # one target per sample, in order
    assert torch.equal(small["owner"][j], small["owner"][pos])  # negatives from the same image
    with torch.no_grad():
        full = crit(forward(model, b), b["owner"], b["target"], b["source"], seeds)
        cut = crit(forward(model, b, keep), small["owner"], None, small["source"], pairs=pairs)
    for name in full:
        assert torch.allclose(full[name], cut[name], atol=1e-6), name
    assert model.training is False  # the mining pass restores the mode it found


def test_triplet_branch_losses_learn_to_separate(sets):
    """The triplet form trains: its branch terms fall well below the margin on a few batches
    (the embedding form's collapse shows only at scale, see README); unknown forms are refused."""
    seed_everything(0)
    b = batch_of(sets, 16)
    model, crit = build(ModelConfig(branch_loss="triplet", dropout=0.0))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    for _ in range(60):
        losses = crit(forward(model, b), b["owner"], b["target"], b["source"], list(range(16)))
        opt.zero_grad()
        losses["total"].backward()
        opt.step()
    assert all(float(losses[k]) < 0.5 * crit.margin for k in ("l", "t", "c")), losses
    with pytest.raises(ValueError, match="branch_form must be one of"):
        build(ModelConfig(branch_loss="hinge"))


def test_tiny_dataset_overfits(sets):
    seed_everything(0)
    samples = sets[0].samples("train")[:12]
    model, crit = build(ModelConfig())
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    acc = 0.0
    for step in range(100):
        model.train()
        b = collate(samples, sets)
        loss = crit(forward(model, b), b["owner"], b["target"], b["source"],
                    [step * 100 + i for i in range(len(samples))])["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        if step % 10 == 9:
            acc = evaluate(model, samples, sets)["top1"]
            if acc == 1.0:
                break
    assert acc == 1.0, f"still {acc:.2f} after {step + 1} steps"


def test_seeded_training_is_deterministic_and_checkpoints_round_trip(tiny, sets, tmp_path):
    tcfg = TrainConfig(epochs=2, batch_size=16, seed=3)
    r1 = train([tiny], ModelConfig(), tcfg, tmp_path / "a", progress=False, sets=sets)
    r2 = train([tiny], ModelConfig(), tcfg, tmp_path / "b", progress=False, sets=sets)
    assert r1["history"] == r2["history"]
    a = torch.load(tmp_path / "a" / "last.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    model, cfg, t2, ck = load_checkpoint(tmp_path / "a" / "last.pt")
    assert cfg == ModelConfig() and t2 == tcfg and ck["epoch"] == 1
    trained, _ = build(cfg)
    trained.load_state_dict(a)
    trained.eval()
    batch = batch_of(sets, 4, "val")
    with torch.no_grad():
        assert torch.equal(forward(model, batch)["score"], forward(trained, batch)["score"])
    # Resume: a run stopped after epoch 1 and resumed equals the uninterrupted one.
    train([tiny], ModelConfig(), TrainConfig(epochs=1, batch_size=16, seed=3), tmp_path / "c",
          progress=False, sets=sets)
    r3 = train([tiny], ModelConfig(), tcfg, tmp_path / "c", progress=False, resume=True, sets=sets)
    assert r3["history"] == r1["history"]


def test_a_run_that_builds_its_caches_trains_like_one_that_loads_them(tiny, tmp_path):
    """Freshly computed features must be laid out as reloaded ones: a channels-last context map
    once made the nCAB convs take another kernel, so the first run on a dataset differed."""
    ds = tmp_path / "fresh"
    shutil.copytree(tiny, ds, ignore=shutil.ignore_patterns(".cache"))
    tcfg = TrainConfig(epochs=1, batch_size=8, seed=5)
    first = train([ds], ModelConfig(), tcfg, tmp_path / "a", progress=False)
    assert (ds / ".cache" / "features").is_dir()
    again = train([ds], ModelConfig(), tcfg, tmp_path / "b", progress=False)
    assert first["history"] == again["history"]
    built = FeatureStore(ds, 25, progress=False).load()["context"]  # computed in this process
    assert all(v.flags["C_CONTIGUOUS"] for v in built.values())


def test_cache_invalidation(tiny, sets, tmp_path):
    ds = tmp_path / "copy"
    shutil.copytree(tiny, ds, ignore=shutil.ignore_patterns(".cache"))
    s1 = FeatureStore(ds, 50, progress=False)
    s1.load()
    assert sorted(s1.built) == ["context", "target", "text"]
    s2 = FeatureStore(ds, 50, progress=False)
    s2.load()
    assert s2.built == []  # nothing recomputed
    s3 = FeatureStore(ds, 25, progress=False)
    s3.load()
    assert s3.built == ["context"]  # delta_c touches the context crops only
    records = Dataset(ds).instructions()
    records[0]["text"] = "bring me the thing in the top left box"
    Dataset(ds).write_instructions(records)
    s4 = FeatureStore(ds, 50, progress=False)
    f = s4.load()
    assert s4.built == ["text"]
    assert f["text"][records[0]["instruction_id"]].shape[1] == 384


def test_cli_end_to_end(tiny, tmp_path, capsys):
    from model.cli import main as mtcm
    ds = tmp_path / "ds"
    shutil.copytree(tiny, ds)
    run = tmp_path / "run"
    assert mtcm(["train", str(ds), "--out", str(run), "--epochs", "2", "--quiet",
                 "--variant", "lab"]) == 0
    assert "best val top-1" in capsys.readouterr().out
    assert mtcm(["eval", str(run / "best.pt"), str(ds), "--split", "all", "--json",
                 "--quiet"]) == 0
    res = json.loads(capsys.readouterr().out)
    n = len(Dataset(ds).instructions())
    assert res["n"] == n and 0.0 <= res["top1"] <= 1.0 and "by_tag" in res
    shutil.rmtree(ds / ".cache")  # so eval loads the encoders to build the features again ...
    assert mtcm(["eval", str(run / "best.pt"), str(ds), "--split", "all", "--json",
                 "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out) == res  # ... and stdout holds only the JSON
    assert mtcm(["eval", str(run / "best.pt"), str(ds), "--split", "all", "--quiet"]) == 0
    text = capsys.readouterr().out  # the printed report gives the layouts the JSON gives
    assert res["by_layout"] and "by layout:" in text
    for layout, v in res["by_layout"].items():
        assert f"  {layout:<18} n={v['n']:<6} top-1 {v['top1']:.4f}" in text
    assert mtcm(["predict", str(run / "best.pt"), str(ds), "--run", "lab-s0", "--split", "all",
                 "--quiet"]) == 0
    preds = Dataset(ds).predictions("lab-s0")
    assert len(preds) == n and validate_dataset(ds) == []
    hits = sum(p["predicted_target_id"] == i["target_id"]
               for p, i in zip(preds, Dataset(ds).instructions()))
    assert hits / n == pytest.approx(res["top1"])  # the file agrees with the metric
    # A split with no instructions is refused by name, and the predictions already written for
    # the run name are kept rather than replaced by an empty file.
    Dataset(ds).write_instructions([i for i in Dataset(ds).instructions() if i["split"] != "test"])
    for command in (["eval"], ["predict", "--run", "lab-s0"], ["explain", "--out", tmp_path / "x"]):
        assert mtcm([command[0], str(run / "best.pt"), str(ds), *map(str, command[1:]),
                     "--split", "test", "--quiet"]) == 2
        assert f"{ds}: no instructions in its test split to score" in capsys.readouterr().err
    assert len(Dataset(ds).predictions("lab-s0")) == n and not (tmp_path / "x").exists()
    assert mtcm(["experiment", str(ds), "--out", str(tmp_path / "e"), "--variants", "lab",
                 "--seeds", "1", "--epochs", "1", "--quiet"]) == 2  # before any run trains
    assert f"{ds}: no instructions in its test split to score" in capsys.readouterr().err
    assert not list(tmp_path.glob("e/runs/*/*.pt"))
    assert mtcm(["train", str(tmp_path / "nope"), "--out", str(run)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_predictor_api_matches_the_dataset_pipeline(tiny, sets, tmp_path):
    from model.predictor import Predictor
    run = tmp_path / "run"
    train([tiny], ModelConfig(), TrainConfig(epochs=1, batch_size=16), run, progress=False, sets=sets)
    # float32 text: what the cached features were made in (bfloat16 is compared on its own).
    p = Predictor.from_checkpoint(run / "best.pt", text_precision="float32")
    ds = Dataset(tiny)
    scene = ds.scenes()[0]
    ins = next(i for i in ds.instructions() if i["scene_id"] == scene["scene_id"])
    boxes = [{"object_id": o["object_id"], "bbox": o["bbox"], "source_id": o["source_id"]}
             for o in scene["objects"]]
    out = p.predict(ds.image_path(scene), boxes, ins["text"], sources=scene["sources"])
    assert [r["object_id"] for r in out["ranking"]] != [] and len(out["ranking"]) == len(boxes)
    scores = [r["score"] for r in out["ranking"]]
    assert scores == sorted(scores, reverse=True) and out["target"] == out["ranking"][0]["object_id"]
    assert out["source"] in {s["source_id"] for s in scene["sources"]}
    a = out["attention"]["context"]
    assert a.shape == (8, 8) and 0 <= a.min() and a.max() <= 1
    # Same scores as the cached-feature path (crops and encoders are the same code).
    model, _, _, _ = load_checkpoint(run / "best.pt")
    from model.train import score_samples
    sample = next(s for s in sets[0].samples(None) if s.instruction["instruction_id"] == ins["instruction_id"])
    (cached, _, _), = score_samples(model, [sample], sets)
    api = {r["index"]: r["score"] for r in out["ranking"]}
    assert [round(api[i], 2) for i in range(len(cached))] == [round(c, 2) for c in cached]
    # Default sources: the four quadrants.
    assert p.predict(ds.image_path(scene), [o["bbox"] for o in scene["objects"]], ins["text"])["source"] in {"tl", "tr", "bl", "br"}
    with pytest.raises(ValueError, match="at least one candidate"):
        p.predict(ds.image_path(scene), [], "bring me the mug")


def test_explain_writes_attention_pictures(tiny, sets, tmp_path):
    from PIL import Image
    from model.cli import main as mtcm
    run = tmp_path / "run"
    train([tiny], ModelConfig(), TrainConfig(epochs=1, batch_size=16), run, progress=False, sets=sets)
    assert mtcm(["explain", str(run / "best.pt"), str(tiny), "--out", str(tmp_path / "pics"),
                 "--split", "all", "--n", "3", "--quiet"]) == 0
    pics = sorted((tmp_path / "pics").glob("*.png"))
    assert len(pics) == 3
    with Image.open(pics[0]) as im:
        assert im.width >= 480 and im.height > im.width * 120 / 160  # picture plus the token strip


def test_experiment_writes_paper_style_tables(tiny, tmp_path):
    from model.cli import main as mtcm
    out = tmp_path / "exp"
    assert mtcm(["experiment", str(tiny), "--out", str(out), "--variants", "mtcm,full",
                 "--seeds", "2", "--delta-c", "0,50", "--epochs", "1", "--lr", "5e-4",
                 "--betas", "0.8,0.95", "--quiet"]) == 0
    ck = torch.load(out / "runs" / "full-dc0-s1" / "best.pt", weights_only=False)
    assert ck["train"]["lr"] == 5e-4 and tuple(ck["train"]["betas"]) == (0.8, 0.95)
    rows = list(__import__("csv").DictReader(open(out / "results.csv")))
    assert {(r["variant"], r["delta_c"]) for r in rows} == {("mtcm", "50"), ("full", "50"), ("full", "0")}
    assert len(rows) == 6
    md = (out / "tables.md").read_text()
    assert "random choice" in md and "Table II" in md and "| 0 |" in md and "±" in md
    assert "| MTCM-AB − MTCM | " in md  # Table III's steps tested (two seeds a variant)
    assert (out / "ablation.png").read_bytes()[:4] == b"\x89PNG"  # and drawn
    assert "top-1 boxes" in md and all(0 <= float(r["top1_boxes"]) <= 1 for r in rows)
    n = [s for s in Dataset(tiny).instructions() if s["split"] == "test"]
    assert all(int(r["n"]) == len(n) for r in rows)
    scenes = Dataset(tiny).scene_index()
    oracle = sum((s["target_id"] in s["matches"]) / len(s["matches"]) for s in n) / len(n)
    chance = sum(1 / len(scenes[s["scene_id"]]["objects"]) for s in n) / len(n)
    assert f"| resolver oracle (ceiling) | exact | {100 * oracle:.1f} |" in md
    assert f"| random choice | exact | {100 * chance:.1f} |" in md


def test_experiment_tests_each_ablation_step_against_seed_noise(tmp_path):
    from scipy.stats import t as t_dist
    from model.protocol.experiment import write_tables
    top1 = {"mtcm": [0.60, 0.62, 0.61], "lab": [0.66, 0.65, 0.69], "lab+tab": [0.64],
            "full": [0.70, 0.72, 0.71]}
    rows = [{"variant": v, "seed": i, "delta_c": 50, "n": 100, "top1": x, "source": 0.9}
            for v, xs in top1.items() for i, x in enumerate(xs)]
    write_tables(rows, {"all": 0.1}, {}, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    # Welch by hand, in points: t = (m1 - m2) / sqrt(s1²/n1 + s2²/n2), Welch–Satterthwaite df.
    a, b = [100 * x for x in top1["lab"]], [100 * x for x in top1["mtcm"]]
    va, vb = statistics.variance(a) / 3, statistics.variance(b) / 3
    t = (statistics.mean(a) - statistics.mean(b)) / (va + vb) ** 0.5
    df = (va + vb) ** 2 / (va ** 2 / 2 + vb ** 2 / 2)
    p = 2 * t_dist.sf(abs(t), df)
    assert f"| LAB − MTCM | +5.67 | {t:.2f} | {df:.1f} | {p:.3f} |" in md
    full_mtcm = next(line for line in md.splitlines() if line.startswith("| MTCM-AB − MTCM |"))
    assert full_mtcm.startswith("| MTCM-AB − MTCM | +10.00 | 12.25 | 4.0 |")  # t = 10 / √(2/3)
    assert full_mtcm.endswith("| < 0.001 |")  # 2 · t.sf(12.25, 4) = 0.00025
    assert "LAB + TAB − LAB" not in md and "MTCM-AB − LAB + TAB" not in md  # one run only
    same = [{**r, "top1": 0.5} for r in rows if r["variant"] in ("mtcm", "full")]
    write_tables(same, {"all": 0.1}, {}, tmp_path)
    assert "| MTCM-AB − MTCM | +0.00 | – | – | – |" in (tmp_path / "tables.md").read_text()


def test_ablation_steps_are_also_tested_paired_by_seed(tmp_path):
    from scipy.optimize import brentq
    from scipy.stats import nct, t as t_dist
    from model.protocol.experiment import write_tables
    top1 = {"mtcm": {0: 0.60, 1: 0.62, 2: 0.61, 3: 0.50},
            "lab": {0: 0.66, 1: 0.65, 2: 0.69, 4: 0.90},  # pairs with MTCM on seeds 0-2 only
            "full": {0: 0.70, 1: 0.72, 2: 0.71}}
    rows = [{"variant": v, "seed": i, "delta_c": 50, "n": 100, "top1": x, "source": 0.9}
            for v, xs in top1.items() for i, x in xs.items()]
    write_tables(rows, {"all": 0.1}, {}, tmp_path)
    md = (tmp_path / "tables.md").read_text()
    assert "# Table III, paired by seed" in md
    # By hand, in points: d = 6, 3, 8 (seeds 3 and 4 ran one side only).
    d = [6.0, 3.0, 8.0]
    sd = statistics.stdev(d)
    t = statistics.mean(d) / (sd / 3 ** 0.5)
    p = 2 * t_dist.sf(abs(t), 2)
    # The detectable step: the shift at which a two-sided paired t on 3 seeds has power 0.8,
    # from the noncentral t directly rather than statsmodels' solver.
    crit = t_dist.ppf(0.975, 2)
    power = lambda es: nct.sf(crit, 2, es * 3 ** 0.5) + nct.cdf(-crit, 2, es * 3 ** 0.5)  # noqa: E731
    mdd = brentq(lambda es: power(es) - 0.8, 0.5, 4.5) * sd  # nct is nan past about 4.9
    half = t_dist.ppf(0.975, 2) * sd / 3 ** 0.5
    ci = f"{statistics.mean(d) - half:+.2f} to {statistics.mean(d) + half:+.2f}"
    assert f"| LAB − MTCM | 3 | +5.67 | {sd:.2f} | {ci} | {t:.2f} | 2 | {p:.3f} | {mdd:.2f} |" in md
    assert "| MTCM-AB − LAB | " not in md  # not a step of Table III
    # full − mtcm moved by exactly 10 on every seed: no spread, so no t.
    assert "| MTCM-AB − MTCM | 3 | +10.00 | 0.00 | – | – | – | – | – |" in md
    assert "LAB + TAB − LAB" not in md  # LAB + TAB never ran


def test_experiment_plan():
    from model.protocol.experiment import plan
    assert plan(("lab", "lab+tab"), (0, 1), (50,)) == [("lab", 0, 50), ("lab+tab", 0, 50),
                                                      ("lab", 1, 50), ("lab+tab", 1, 50)]
    assert plan(("mtcm", "full"), (0,), (0, 50)) == [("mtcm", 0, 50), ("full", 0, 50),
                                                     ("full", 0, 0)]
    assert plan(("mtcm",), (0,), (25, 75)) == [("mtcm", 0, 25), ("full", 0, 25), ("full", 0, 75)]


def test_skipped_runs_leave_the_plan_and_a_stray_name_is_refused():
    from model.protocol.experiment import leave_out, plan
    runs = plan(("mtcm", "full"), (3, 4), (0, 50))
    assert leave_out(runs, [("mtcm", 3, None), ("full", 4, 0)]) == [
        ("full", 3, 50), ("mtcm", 4, 50), ("full", 4, 50), ("full", 3, 0)]
    assert leave_out(runs, [("full", 3, None)]) == [
        ("mtcm", 3, 50), ("mtcm", 4, 50), ("full", 4, 50), ("full", 4, 0)]  # both delta_cs
    for stray, says in (([("lab", 3, None)], "not in the plan: lab:3 "),
                        ([("mtcm", 3, 0)], "not in the plan: mtcm:3:0 "),
                        ([("mtcm", 3, None), ("full", 5, None)], "not in the plan: full:5 ")):
        with pytest.raises(ValueError, match=says):
            leave_out(runs, stray)
    with pytest.raises(ValueError, match="leaves out every run"):
        leave_out(plan(("mtcm",), (0,), (50,)), [("mtcm", 0, 50)])


def test_two_process_torchrun_equals_one_process(tiny, tmp_path):
    """DDP over gloo: 2 processes on half batches reach the same accuracy as 1 process.

    In float32 the two runs differ by rounding (the gradient sums are ordered differently) and
    Adam lets that grow, which flips near-tied decisions of an untrained model; float64 keeps
    the difference at rounding level, so the comparison can be exact."""
    import subprocess
    import sys
    from pathlib import Path
    torchrun = Path(sys.executable).with_name("torchrun")
    common = [str(tiny), "--epochs", "3", "--batch-size", "16", "--norm", "layer",
              "--dropout", "0", "--quiet", "--seed", "1", "--float64",
              "--no-adapt-vision"]  # several processes do not adapt by default; one would
    one = subprocess.run([sys.executable, "-m", "model", "train", *common, "--out",
                          str(tmp_path / "one")], capture_output=True, text=True, timeout=600)
    assert one.returncode == 0, one.stderr[-2000:]
    import socket
    with socket.socket() as sock:  # a free port for the rendezvous, not a fixed one
        sock.bind(("127.0.0.1", 0))
        port = str(sock.getsockname()[1])
    two = subprocess.run([str(torchrun), "--nproc-per-node", "2", "--master-addr", "127.0.0.1",
                          "--master-port", port,
                          "-m", "model", "train", *common, "--out", str(tmp_path / "two")],
                         capture_output=True, text=True, timeout=600)
    assert two.returncode == 0, two.stderr[-2000:]
    h1 = torch.load(tmp_path / "one" / "last.pt", weights_only=False)["history"]
    h2 = torch.load(tmp_path / "two" / "last.pt", weights_only=False)["history"]
    assert [h["val_top1"] for h in h1] == [h["val_top1"] for h in h2]
    w1 = torch.load(tmp_path / "one" / "last.pt", weights_only=False)["model"]
    w2 = torch.load(tmp_path / "two" / "last.pt", weights_only=False)["model"]
    assert max(float((w1[k] - w2[k]).abs().max()) for k in w1) < 1e-9
