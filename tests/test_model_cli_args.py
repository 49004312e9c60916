"""``mtcm``'s arguments are checked as they are parsed: a mistyped split, seed, rate or share
fails at once with a message naming the option, not after minutes of feature loading (or, for
a split, by scoring nothing); a folder with no scenes or no instructions is named, with the
command that fills it, before any encoder loads."""
from __future__ import annotations

import shutil

import pytest

REFUSED = [
    (["eval", "ck.pt", "ds", "--split", "tset"], "argument --split: invalid choice: 'tset'"),
    (["predict", "ck.pt", "ds", "--run", "r", "--split", "valid"],
     "argument --split: invalid choice: 'valid'"),
    (["explain", "ck.pt", "ds", "--out", "o", "--split", "Test"],
     "argument --split: invalid choice: 'Test'"),
    (["experiment", "ds", "--out", "o", "--split", "dev"], "argument --split: invalid choice"),
    (["explain", "ck.pt", "ds", "--out", "o", "--n", "-3"], "--n must be at least 1, got -3"),
    (["explain", "ck.pt", "ds", "--out", "o", "--n", "0"], "--n must be at least 1, got 0"),
    (["train", "ds", "--out", "o", "--seed", "-1"], "--seed must lie in 0 .. 4294967295, got -1"),
    (["train", "ds", "--out", "o", "--seed", str(2**32)], "--seed must lie in 0 .. 4294967295"),
    (["adapt-vision", "ds", "--out", "w.pth", "--seed", "-2"], "--seed must lie in 0 .."),
    (["train", "ds", "--out", "o", "--dropout", "1"], "--dropout must lie in [0, 1), got 1"),
    (["experiment", "ds", "--out", "o", "--input-dropout", "-0.1"],
     "--input-dropout must lie in [0, 1), got -0.1"),
    (["train", "ds", "--out", "o", "--lr", "0"], "--lr must be positive and finite, got 0"),
    (["train", "ds", "--out", "o", "--lr", "nan"], "--lr must be positive and finite, got nan"),
    (["train", "ds", "--out", "o", "--lr", "fast"], "expected a number, got 'fast'"),
    (["train", "ds", "--out", "o", "--weight-decay", "-0.001"], "--weight-decay must be 0 or more"),
    (["import-pfnpic", "src", "--out", "o", "--split-x", "0"],
     "--split-x must lie strictly between 0 and 1, got 0"),
    (["import-pfnpic", "src", "--out", "o", "--split-y", "1.5"],
     "--split-y must lie strictly between 0 and 1, got 1.5"),
]


@pytest.mark.parametrize("argv, says", REFUSED, ids=[" ".join(a[:1] + a[-2:]) for a, _ in REFUSED])
def test_a_bad_argument_is_refused_by_name_before_anything_loads(argv, says, mtcm_cli):
    r = mtcm_cli(*argv)
    assert r.code == 2 and says in r.err, r.err


def test_a_negative_loss_weight_is_refused_before_anything_loads(mtcm_cli, tmp_path):
    r = mtcm_cli("train", tmp_path / "no-such-dataset", "--out", tmp_path / "o",
                 "--language-source", "-0.5")
    assert r.code == 2 and "language_source are loss weights: they must be >= 0" in r.err
    assert not (tmp_path / "o").exists()


def test_the_valid_values_still_parse():
    from model.cli import parser
    a = parser().parse_args(["eval", "ck.pt", "ds", "--split", "all"])
    assert a.split == "all"
    a = parser().parse_args(["train", "ds", "--out", "o", "--seed", str(2**32 - 1), "--dropout",
                             "0", "--lr", "2e-4", "--weight-decay", "0"])
    assert (a.seed, a.dropout, a.lr, a.weight_decay) == (2**32 - 1, 0.0, 2e-4, 0.0)
    a = parser().parse_args(["import-pfnpic", "src", "--out", "o"])
    assert (a.split_x, a.split_y) == (0.49, 0.50)


def test_help_names_every_command(mtcm_cli):
    r = mtcm_cli("--help")
    assert r.code == 0
    for command, says in (("eval", "top-1 target and source accuracy"),
                          ("predict", "write predictions/<run>.jsonl")):
        assert any(line.split()[:1] == [command] and says in line for line in r.out.splitlines()), r.out


def test_a_folder_without_scenes_or_instructions_is_named_with_the_command_that_fills_it(
        tiny, tmp_path, mtcm_cli):
    """`scenegen --scenes N` writes no instructions by default; training on such a folder
    once died deep in the tokenizer (IndexError) instead of saying what is missing."""
    bare = tmp_path / "bare"
    bare.mkdir()
    r = mtcm_cli("train", str(bare), "--out", str(tmp_path / "r1"), "--quiet")
    assert r.code == 2 and f"{bare / 'scenes.jsonl'}: file is missing" in r.err, r.err
    scenes_only = tmp_path / "scenes-only"
    shutil.copytree(tiny, scenes_only, ignore=shutil.ignore_patterns("instructions.jsonl",
                                                                      ".cache"))
    r = mtcm_cli("train", str(scenes_only), "--out", str(tmp_path / "r2"), "--quiet")
    assert r.code == 2 and "instructions.jsonl: file is missing" in r.err, r.err
    assert f"scenegen instruct {scenes_only}" in r.err
    (scenes_only / "instructions.jsonl").write_text("")
    r = mtcm_cli("experiment", str(scenes_only), "--out", str(tmp_path / "r3"), "--seeds", "1")
    assert r.code == 2 and "instructions.jsonl: no records" in r.err, r.err
