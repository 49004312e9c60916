"""benchmarks/every_addition_recipe.sh: a protocol tabled with full's held rows must share their
vision encoder, so the recipe refuses to start one on a lite8x4k.pth of another hash (the
adaptation follows the CPU's float kernels), and goes on where the hash is the one named."""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

RECIPE = Path(__file__).resolve().parents[1] / "benchmarks" / "every_addition_recipe.sh"


def prepared(tmp_path: Path) -> tuple[Path, str]:
    """A recipe folder past its data and adaptation steps, whose encoder file is no real one."""
    for name in ("ds3000", "ds1000", "ds1000x6"):
        (tmp_path / name).mkdir(parents=True)
        (tmp_path / name / ".done").touch()
    weights = tmp_path / "lite8x4k.pth"
    weights.write_bytes(b"an encoder made on some other CPU")
    return tmp_path, hashlib.sha256(weights.read_bytes()).hexdigest()[:16]


def recipe(folder: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"  # mtcm, python
    return subprocess.run(["bash", str(RECIPE), str(folder), *args], capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PATH": path, **env})


def test_an_ablation_on_another_encoder_than_fulls_rows_is_refused_by_name(tmp_path):
    folder, got = prepared(tmp_path)
    done = recipe(folder, "mtcm,lab", "1", "0", EPOCHS="3")
    assert done.returncode == 3, done.stderr
    assert f"lite8x4k.pth is {got}" in done.stderr
    assert "trained on faa98a5ce591415a" in done.stderr  # the three-epoch rows' encoder
    assert "protocol:" not in done.stdout and not (folder / "protocol").exists()
    two = recipe(folder, "lab+tab", "1", "0")  # two epochs: full's rows are on the first encoder
    assert two.returncode == 3 and "trained on bcc1ed11ca5f84cf" in two.stderr


def test_the_named_encoder_or_any_lets_the_protocol_start(tmp_path):
    folder, got = prepared(tmp_path)
    for encoder in (got, "any"):
        done = recipe(folder, "mtcm", "1", "0", EPOCHS="3", ENCODER=encoder)
        # past the guard the protocol starts, and stops at the first thing the folder lacks
        assert "protocol: mtcm" in done.stdout, done.stdout + done.stderr
        assert done.returncode not in (0, 3)
        assert "ds3000/scenes.jsonl: file is missing" in done.stderr, done.stderr


def test_vision_takes_the_named_file_in_place_of_the_adaptation_and_the_check_still_applies(
        tmp_path):
    folder, got = prepared(tmp_path / "exp")
    kept = tmp_path / "kept.pth"
    (folder / "lite8x4k.pth").rename(kept)
    done = recipe(folder, "mtcm,lab", "1", "0", EPOCHS="3", VISION=str(kept))
    assert "(VISION), no adaptation" in done.stdout and "vision adaptation" not in done.stdout
    assert (folder / "lite8x4k.pth").read_bytes() == kept.read_bytes()
    assert done.returncode == 3 and f"lite8x4k.pth is {got}" in done.stderr  # the same guard


def test_vision_naming_no_file_stops_before_anything_is_made(tmp_path):
    done = recipe(tmp_path / "exp", VISION=str(tmp_path / "no-such.pth"))
    assert done.returncode == 2
    assert f"VISION={tmp_path / 'no-such.pth'}: no such file" in done.stderr
    assert not (tmp_path / "exp").exists()  # no dataset was begun


def test_kernels_are_capped_at_avx2_unless_the_second_encoder_is_expected(tmp_path):
    folder, _ = prepared(tmp_path / "exp")
    # three epochs without full: full's held rows are on the second encoder, AVX512's own
    three = recipe(folder, "mtcm,lab", "1", "0", EPOCHS="3")
    assert "(kernels native; torch's CPU capability here:" in three.stdout, three.stdout
    capped = "(kernels avx2; torch's CPU capability here: AVX2)"  # torch saw the cap
    assert capped in recipe(folder, "lab+tab", "1", "0").stdout  # two epochs: the first encoder
    assert capped in recipe(folder, "mtcm,lab", "1", "0", EPOCHS="3", KERNELS="avx2").stdout
    bad = recipe(tmp_path / "new", KERNELS="avx512")
    assert bad.returncode == 2
    assert "KERNELS=avx512: not avx2 or native" in bad.stderr
    assert not (tmp_path / "new").exists()  # refused before any dataset was begun
