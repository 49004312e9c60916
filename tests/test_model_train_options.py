"""Training options: the learning-rate schedule (its curve, that training follows it, and that
a run which crashed part way and was resumed follows the same curve as one that never stopped)
and the joint space's width."""
from __future__ import annotations

import math

import pytest
import torch

import model.train as train_mod
from model.cli import main as mtcm
from model.config import ModelConfig, TrainConfig, preset
from model.train import learning_rate, train


def test_cosine_anneals_from_lr_to_zero_and_constant_stays():
    cos, const = TrainConfig(lr=1e-3, lr_schedule="cosine"), TrainConfig(lr=1e-3)
    rates = [learning_rate(cos, s, 100) for s in range(100)]
    assert rates[0] == pytest.approx(1e-3) and rates[50] == pytest.approx(5e-4)
    assert rates[99] < 1e-6 and all(a > b for a, b in zip(rates, rates[1:]))
    assert {learning_rate(const, s, 100) for s in range(100)} == {1e-3}


def test_a_bad_schedule_is_refused_by_name(capsys):
    with pytest.raises(ValueError, match="lr_schedule must be one of constant, cosine"):
        TrainConfig(lr_schedule="linear")
    with pytest.raises(SystemExit):
        mtcm(["train", "x", "--out", "y", "--lr-schedule", "linear"])
    assert "invalid choice: 'linear'" in capsys.readouterr().err


def test_training_follows_the_schedule(tiny, sets, tmp_path):
    tcfg = TrainConfig(epochs=2, batch_size=16, seed=1, lr_schedule="cosine")
    r = train([tiny], ModelConfig(), tcfg, tmp_path / "cos", progress=False, sets=sets)
    ck = torch.load(tmp_path / "cos" / "last.pt", weights_only=False)
    steps = math.ceil(len(sets[0].samples("train")) / 16)
    last = ck["optimizer"]["param_groups"][0]["lr"]
    assert last == pytest.approx(learning_rate(tcfg, 2 * steps - 1, 2 * steps)) and last < 1e-4
    flat = train([tiny], ModelConfig(), TrainConfig(epochs=2, batch_size=16, seed=1),
                 tmp_path / "flat", progress=False, sets=sets)
    assert r["history"][0] != flat["history"][0]  # the rate already falls in the first epoch


def test_a_resumed_cosine_run_equals_an_uninterrupted_one(tiny, sets, tmp_path, monkeypatch):
    tcfg = TrainConfig(epochs=2, batch_size=16, seed=2, lr_schedule="cosine")
    whole = train([tiny], ModelConfig(), tcfg, tmp_path / "whole", progress=False, sets=sets)
    real, calls = train_mod.evaluate, []

    def crash_in_second_validation(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("killed")
        return real(*a, **kw)

    monkeypatch.setattr(train_mod, "evaluate", crash_in_second_validation)
    with pytest.raises(RuntimeError, match="killed"):
        train([tiny], ModelConfig(), tcfg, tmp_path / "cut", progress=False, sets=sets)
    monkeypatch.setattr(train_mod, "evaluate", real)
    resumed = train([tiny], ModelConfig(), tcfg, tmp_path / "cut", progress=False, resume=True,
                    sets=sets)
    assert resumed["history"] == whole["history"]


def test_embed_dim_overrides_either_preset_and_a_bad_width_is_refused(tiny, tmp_path, capsys):
    assert preset("paper", embed_dim=256).embed_dim == 256
    assert preset("paper").embed_dim == 1024 and preset("paper").lstm_hidden == 1024
    run = tmp_path / "run"
    assert mtcm(["train", str(tiny), "--out", str(run), "--epochs", "1", "--quiet",
                 "--embed-dim", "24"]) == 0
    ck = torch.load(run / "best.pt", weights_only=False)
    assert ck["config"]["embed_dim"] == 24 and ck["model"]["proj_t.weight"].shape[0] == 24
    for bad, why in (("0", "at least 1, got 0"), ("wide", "whole number, got 'wide'")):
        with pytest.raises(SystemExit):
            mtcm(["train", str(tiny), "--out", str(run), "--embed-dim", bad])
        assert why in capsys.readouterr().err


def test_a_run_killed_inside_an_epoch_resumes_from_its_last_batch(tiny, sets, tmp_path,
                                                                  monkeypatch):
    tcfg = TrainConfig(epochs=2, batch_size=8, seed=3, lr_schedule="cosine")
    whole = train([tiny], ModelConfig(), tcfg, tmp_path / "whole", progress=False, sets=sets,
                  checkpoint_seconds=None)
    steps = math.ceil(len(sets[0].samples("train")) / 8)
    assert steps >= 3
    real, calls = train_mod.mine_negatives, []

    def killed_in_second_epoch(*a, **kw):
        calls.append(1)
        if len(calls) == steps + 3:  # the third batch of epoch 2: two of it are done
            raise RuntimeError("killed")
        return real(*a, **kw)

    monkeypatch.setattr(train_mod, "mine_negatives", killed_in_second_epoch)
    with pytest.raises(RuntimeError, match="killed"):
        train([tiny], ModelConfig(), tcfg, tmp_path / "cut", progress=False, sets=sets,
              checkpoint_seconds=0)  # a checkpoint after every batch
    monkeypatch.setattr(train_mod, "mine_negatives", real)
    ck = torch.load(tmp_path / "cut" / "last.pt", weights_only=False)
    assert (ck["epoch"], ck["step"]) == (1, 2) and len(ck["history"]) == 1

    resumed_calls = []
    monkeypatch.setattr(train_mod, "mine_negatives",
                        lambda *a, **kw: resumed_calls.append(1) or real(*a, **kw))
    resumed = train([tiny], ModelConfig(), tcfg, tmp_path / "cut", progress=False, resume=True,
                    sets=sets, checkpoint_seconds=0)
    assert len(resumed_calls) == steps - 2  # only the batches the kill left
    assert resumed["history"] == whole["history"]  # the epoch's loss sums carried over too
    a = torch.load(tmp_path / "whole" / "last.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "cut" / "last.pt", weights_only=False)
    assert "step" not in b  # the epoch's end replaced the checkpoint inside it
    assert all(torch.equal(a[k], b["model"][k]) for k in a)


def test_checkpoint_minutes_is_checked(capsys):
    for bad in ("-1", "soon", "nan"):
        with pytest.raises(SystemExit):
            mtcm(["train", "x", "--out", "y", "--checkpoint-minutes", bad])
        assert "--checkpoint-minutes" in capsys.readouterr().err


@pytest.mark.parametrize("option, field", [("--epochs", "epochs"), ("--batch-size", "batch_size"),
                                           ("--patience", "patience")])
def test_counts_of_zero_are_refused_before_any_feature_loads(option, field, capsys):
    for command in (["train", "x", "--out", "y"], ["experiment", "x", "--out", "y"]):
        if option != "--epochs" and command[0] == "experiment":
            continue  # the protocol takes only --epochs of these
        with pytest.raises(SystemExit):
            mtcm([*command, option, "0"])
        assert f"{option} must be at least 1, got 0" in capsys.readouterr().err
    with pytest.raises(ValueError, match=f"{field} must be at least 1, got 0"):
        TrainConfig(**{field: 0})


def test_a_negative_or_mistyped_delta_c_is_refused(capsys):
    for bad, says in (("-5", "--delta-c must be 0 or more, got -5"),
                      ("x", "expected a whole number, got 'x'")):
        with pytest.raises(SystemExit):
            mtcm(["train", "x", "--out", "y", "--delta-c", bad])
        assert says in capsys.readouterr().err
