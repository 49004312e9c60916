"""Settings from files and flags: strict, with errors that name the problem."""
from __future__ import annotations

import pytest


from scenegen.config import ConfigError, GenConfig, build, load_file
from scenegen.dataset import Dataset


def test_toml_and_yaml_files_configure_a_run(cli, tmp_path):
    toml = tmp_path / "gen.toml"
    toml.write_text('scenes = 3\nlayout = "room"\nseed = 21\nwidth = 160\nheight = 120\n'
                    'room_objects = [3, 4]\n')
    out = tmp_path / "a"
    r = cli("--config", toml, "--out", out, "--quiet")
    assert r.code == 0, r.err
    m = Dataset(out).manifest
    assert m["config"]["layout"] == "room" and m["config"]["room_objects"] == [3, 4]
    assert m["counts"]["scenes"] == 3 and m["base_seed"] == 21
    yaml = tmp_path / "gen.yaml"
    yaml.write_text("scenes: 2\nlayout: boxes\nbox-objects: 4-6\nwidth: 160\nheight: 120\n")
    out2 = tmp_path / "b"
    assert cli("--config", yaml, "--out", out2, "--seed", "5", "--quiet").code == 0
    m = Dataset(out2).manifest
    assert m["config"]["box_objects"] == [4, 6]
    assert m["base_seed"] == 5  # the flag overrides the file


def test_unknown_key_in_a_config_file(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("scenes = 3\nlayuot = 'room'\n")
    with pytest.raises(ConfigError, match=r"c.toml: unknown setting 'layuot' \(did you mean 'layout'\?\)"):
        load_file(f)
    f.write_text("scenes = [")
    with pytest.raises(ConfigError, match="is not valid"):
        load_file(f)
    g = tmp_path / "c.json"
    g.write_text("{}")
    with pytest.raises(ConfigError, match="must end in .toml, .yaml or .yml"):
        load_file(g)


@pytest.mark.parametrize("args, message", [
    (["--scenes", "0"], "scenes must be a positive integer, got 0"),
    (["--scenes", "three"], "argument --scenes: invalid int value: 'three'"),
    (["--layout", "kitchen"], "argument --layout: invalid choice: 'kitchen'"),
    (["--box-objects", "9-3"], "box_objects must satisfy 1 <= MIN <= MAX <= 60, got 9-3"),
    (["--box-objects", "a-b"], "--box-objects must look like MIN-MAX"),
    (["--width", "10"], "width must be an integer from 32 to 4096 pixels, got 10"),
    (["--shard", "3/3"], "--shard K/N needs 0 <= K < N"),
    (["--min-visible", "2"], "min_visible must lie in [0, 1], got 2.0"),
    (["--workers", "-1"], "workers must be a non-negative integer"),
    (["--scnes", "3"], "unrecognized arguments: --scnes 3"),
    (["--scene", "3"], "unrecognized arguments: --scene 3"),  # no silent abbreviations
    (["inpsect", "x"], "unknown command 'inpsect' (did you mean 'inspect'?)"),
])
def test_bad_arguments_fail_loudly(cli, tmp_path, args, message):
    out = tmp_path / "never"
    r = cli(*args, "--out", out)
    assert r.code == 2 and message in r.err, r.err
    assert not out.exists()


def test_argparse_errors_carry_the_message(capsys):
    from scenegen.cli import main
    with pytest.raises(SystemExit) as e:
        main(["--scenes", "three"])
    assert e.value.code == 2
    assert "invalid int value: 'three'" in capsys.readouterr().err


def test_config_defaults_and_splits():
    cfg = GenConfig()
    assert (cfg.scenes, cfg.layout, cfg.width, cfg.height) == (300, "boxes", 640, 480)
    with pytest.raises(ConfigError, match="splits must be three non-negative shares summing to 1"):
        GenConfig(splits=(0.5, 0.1, 0.1))
    cfg, run = build({"splits": [0.7, 0.15, 0.15], "workers": 3, "shard": "1/4"})
    assert cfg.splits == (0.7, 0.15, 0.15) and run.workers == 3 and run.shard == (1, 4)


def test_dataset_commands_report_a_missing_folder(cli, tmp_path):
    r = cli("inspect", tmp_path / "nope")
    assert r.code == 2 and "dataset folder does not exist" in r.err
    r = cli("validate", tmp_path)
    assert r.code == 1 and "no manifest" in r.err
