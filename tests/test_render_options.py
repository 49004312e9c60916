"""Rendering options: camera noise and blur touch the RGB image only; the renderer choice (EGL
where a GPU renders it, TinyRenderer otherwise) is said once and recorded in the manifest; bad
values are one-line errors.  Real PyBullet throughout; the CLI runs as a subprocess."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import run_subprocess

from scenegen import camera_effects, scene, sim as sim_mod
from scenegen.config import ConfigError, GenConfig, build
from scenegen.sim import EglProbe, RendererUnavailable, Sim, choose_renderer

SMALL = ["--width", "160", "--height", "120", "--box-objects", "4-8", "--room-objects", "3-5",
         "--workers", "1", "--quiet"]


def _digests(folder: Path) -> dict[str, str]:
    return {str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted(folder.rglob("*")) if f.is_file() and f.name != "dataset.json"}


# --------------------------------------------------------------------------- noise and blur

@pytest.fixture(scope="module")
def tiny_sim():
    s = Sim("tiny")
    yield s
    s.close()


@pytest.mark.parametrize("layout", ["boxes", "room"])
def test_noise_and_blur_change_the_image_only(tiny_sim, layout):
    off = GenConfig(scenes=2, layout=layout, width=160, height=120, box_objects=(4, 8),
                    renderer="tiny")
    on = GenConfig(scenes=2, layout=layout, width=160, height=120, box_objects=(4, 8),
                   renderer="tiny", camera_noise=4.0, blur=1.2)
    for index in (0, 1):
        rec0, rgb0, mask0 = scene.build_scene(tiny_sim, off, index)
        rec1, rgb1, mask1 = scene.build_scene(tiny_sim, on, index)
        assert rec1 == rec0  # poses, boxes, visible fractions, light, camera: all the same
        assert np.array_equal(mask1, mask0)  # the mask is never blurred
        assert not np.array_equal(rgb1, rgb0)
        assert rgb1.shape == rgb0.shape and rgb1.dtype == np.uint8
        # the same scene with the same effects is the same image
        assert np.array_equal(scene.build_scene(tiny_sim, on, index)[1], rgb1)


def test_the_effects_are_blur_then_noise_from_their_own_generator():
    rgb = np.zeros((40, 50, 3), np.uint8)
    rgb[:, 25:] = 200
    assert camera_effects.apply(rgb, 7) is rgb  # off: untouched
    noisy = camera_effects.apply(rgb, 7, noise=3.0)
    grain = np.random.default_rng([7, 0xC0FFEE]).normal(0.0, 3.0, rgb.shape)
    assert np.array_equal(noisy, np.clip(np.rint(rgb + grain), 0, 255).astype(np.uint8))
    diff = noisy.astype(float) - rgb
    assert 2.5 < diff[:, 27:].std() < 3.5  # away from the clipped black half
    assert not np.array_equal(camera_effects.apply(rgb, 8, noise=3.0), noisy)  # per scene
    blurred = camera_effects.apply(rgb, 7, blur=2.0)
    assert blurred[:, 0].max() == 0 and blurred[:, -1].min() == 200  # far from the edge: kept
    assert 0 < blurred[20, 24, 0] < 200 and 0 < blurred[20, 25, 0] < 200  # the edge: soft
    both = camera_effects.apply(rgb, 7, noise=3.0, blur=2.0)
    expect = np.clip(np.rint(blurred + grain), 0, 255).astype(np.uint8)
    assert np.array_equal(both, expect)


def test_cli_noise_and_blur_leave_records_and_masks_byte_identical(tmp_path):
    args = ["--scenes", "2", "--layout", "mixed", "--seed", "11", *SMALL, "--renderer", "tiny"]
    r0 = run_subprocess(*args, "--out", "plain", cwd=tmp_path)
    r1 = run_subprocess(*args, "--out", "noisy", "--camera-noise", "2.5", "--blur", "0.8",
                        cwd=tmp_path)
    assert r0.returncode == 0 and r1.returncode == 0, r0.stderr + r1.stderr
    plain, noisy = _digests(tmp_path / "plain"), _digests(tmp_path / "noisy")
    assert sorted(plain) == sorted(noisy)
    for name in plain:
        if name.startswith("images/"):
            assert plain[name] != noisy[name], name
        else:  # scenes.jsonl and masks/
            assert plain[name] == noisy[name], name
    config = json.loads((tmp_path / "noisy" / "dataset.json").read_text())["config"]
    assert config["camera_noise"] == 2.5 and config["blur"] == 0.8
    # Resuming with other effects is refused: they are part of the dataset's content.
    r2 = run_subprocess(*args, "--out", "noisy", "--camera-noise", "1", cwd=tmp_path)
    assert r2.returncode == 2 and "camera_noise=2.5" in r2.stderr and "Traceback" not in r2.stderr


@pytest.mark.parametrize("args, message", [
    (["--camera-noise", "-1"], "camera_noise must be a number of 8-bit levels from 0 to 64 "
                               "(0 = off), got -1.0"),
    (["--camera-noise", "lots"], "camera_noise must be a number of 8-bit levels from 0 to 64 "
                                 "(0 = off), got 'lots'"),
    (["--blur", "25"], "blur must be a number of pixels from 0 to 20 (0 = off), got 25.0"),
    (["--blur", "nan"], "blur must be a number of pixels from 0 to 20 (0 = off), got nan"),
    (["--renderer", "vulkan"], "renderer must be one of auto, tiny, egl, got 'vulkan'"),
])
def test_bad_values_are_one_line_errors(tmp_path, args, message):
    r = run_subprocess("--scenes", "1", "--out", "never", *args, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"scenegen: error: {message}"]
    assert not (tmp_path / "never").exists()


def test_bad_values_in_a_config_file(tmp_path):
    for text, message in (("camera_noise = true\n", "camera_noise must be a number"),
                          ("blur = [1]\n", "blur must be a number"),
                          ("renderer = 'EGL'\n", "renderer must be one of auto, tiny, egl")):
        (tmp_path / "gen.toml").write_text(text)
        r = run_subprocess("--config", "gen.toml", "--scenes", "1", "--out", "never",
                           cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert lines[0].startswith("scenegen: error: ") and message in lines[0]
    with pytest.raises(ConfigError, match="camera_noise"):
        build({"camera_noise": -0.5})
    assert build({"camera_noise": 3, "blur": "0.5"})[0].blur == 0.5


# --------------------------------------------------------------------------- renderer choice

def _probe(loaded=True, renders=True, gl="NVIDIA H100 PCIe/PCIe/SSE2", why="matches"):
    return lambda: EglProbe(loaded, renders, gl, why)


def test_choose_renderer_takes_egl_only_on_a_gpu(monkeypatch):
    def never():
        raise AssertionError("no probe wanted")
    assert choose_renderer("tiny", probe=never).renderer == "tiny"
    assert choose_renderer("auto", "v1", probe=never).renderer == "tiny"  # v1 reproduces
    monkeypatch.setattr(sim_mod, "gpu_device_nodes", lambda: [])
    no_gpu = choose_renderer("auto", "v2", probe=never)
    assert (no_gpu.renderer, no_gpu.requested) == ("tiny", "auto") and "no GPU" in no_gpu.why
    monkeypatch.setattr(sim_mod, "gpu_device_nodes", lambda: ["/dev/nvidia0"])
    gpu = choose_renderer("auto", "v2", probe=_probe())
    assert gpu.renderer == "egl" and gpu.gl_renderer.startswith("NVIDIA")
    assert gpu.to_record() == {"renderer": "egl", "requested": "auto",
                               "gl_renderer": gpu.gl_renderer, "why": gpu.why}
    software = choose_renderer("auto", "v2", probe=_probe(gl="llvmpipe (LLVM 15.0.6, 256 bits)"))
    assert software.renderer == "tiny" and "software" in software.why
    wrong = choose_renderer("auto", "v2", probe=_probe(renders=False, why="bodies missing"))
    assert wrong.renderer == "tiny" and wrong.why == "bodies missing"
    with pytest.raises(RendererUnavailable, match="renderer egl is not available on this "
                                                  "machine: .*software"):
        choose_renderer("egl", "v2", probe=_probe(gl="llvmpipe"))
    assert choose_renderer("egl", "v1", probe=_probe()).renderer == "egl"  # asked for: given


def test_the_check_scene_comparison_finds_a_missing_body():
    seg = np.full((20, 20), -1)
    seg[2:8, 2:8], seg[10:18, 10:18] = 0, 1
    rgb = np.full((20, 20, 3), 100, np.int16)
    assert sim_mod.compare_check_renders(rgb, seg, rgb, seg)[0]
    missing = seg.copy()
    missing[missing == 1] = -1  # a body made before the plugin: never drawn
    ok, why = sim_mod.compare_check_renders(rgb, missing, rgb, seg)
    assert not ok and "shows bodies [0]" in why
    assert not sim_mod.compare_check_renders(rgb + 60, seg, rgb, seg)[0]


def test_auto_says_once_which_renderer_and_records_it(tmp_path):
    r = run_subprocess("--scenes", "2", "--layout", "boxes", "--out", "auto", *SMALL,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    said = [line for line in r.stderr.splitlines() if line.startswith("scenegen: renderer ")]
    assert len(said) == 1, r.stderr
    render = json.loads((tmp_path / "auto" / "dataset.json").read_text())["render"]
    expected = choose_renderer("auto", "v2")  # what this machine gives
    assert render["requested"] == "auto" and render["renderer"] == expected.renderer
    assert said[0].startswith(f"scenegen: renderer {expected.renderer}: ")
    if expected.renderer == "tiny":  # then the fallback is exactly TinyRenderer
        t = run_subprocess("--scenes", "2", "--layout", "boxes", "--out", "tiny", *SMALL,
                           "--renderer", "tiny", cwd=tmp_path)
        assert t.returncode == 0, t.stderr
        assert _digests(tmp_path / "tiny") == _digests(tmp_path / "auto")
        manifest = json.loads((tmp_path / "tiny" / "dataset.json").read_text())
        assert manifest["render"] == {"renderer": "tiny", "requested": "tiny",
                                      "gl_renderer": None, "why": "asked for"}


def test_egl_either_works_or_fails_in_one_line(tmp_path):
    r = run_subprocess("--scenes", "1", "--layout", "boxes", "--out", "egl", *SMALL,
                       "--renderer", "egl", cwd=tmp_path)
    assert "Traceback" not in r.stderr
    if r.returncode == 0:  # a machine whose GPU renders EGL
        render = json.loads((tmp_path / "egl" / "dataset.json").read_text())["render"]
        assert render["renderer"] == "egl" and render["gl_renderer"]
    else:
        assert r.returncode == 2
        errors = [line for line in r.stderr.splitlines() if "error" in line]
        assert len(errors) == 1 and errors[0].startswith(
            "scenegen: error: renderer egl is not available on this machine: "), r.stderr
        assert errors[0].endswith("use --renderer tiny or auto")
        assert not (tmp_path / "egl").exists()


def test_the_real_probe_reports_what_it_found():
    found = sim_mod.probe_egl()
    assert isinstance(found.why, str) and found.why and "\n" not in found.why
    if found.loaded and found.renders:
        assert found.gl_renderer  # the plugin said which GL draws
    if not sim_mod.gpu_device_nodes():
        assert not found.gpu  # no GPU device file, no GPU renderer


EGL_CHILD = textwrap.dedent("""
    import json, numpy as np
    from scenegen import scene
    from scenegen.config import GenConfig
    from scenegen.sim import Sim, probe_egl
    probe = probe_egl()
    if not (probe.loaded and probe.renders):
        print(json.dumps({"skip": probe.why})); raise SystemExit
    out = {}
    for layout in ("boxes", "room"):
        cfg = GenConfig(scenes=3, layout=layout, width=160, height=120, box_objects=(4, 8),
                        room_objects=(3, 5), renderer="egl")
        egl, tiny = Sim("egl"), Sim("tiny")
        runs = [scene.build_scene(egl, cfg, i) for i in (0, 1, 2)]
        again = scene.build_scene(egl, cfg, 0)      # after scenes 1 and 2 in the same Sim
        fresh = Sim("egl"); first = scene.build_scene(fresh, cfg, 2)   # alone, in a new one
        ref = scene.build_scene(tiny, cfg, 0)
        out[layout] = {
            "history_free": bool(np.array_equal(again[1], runs[0][1])
                                 and np.array_equal(first[1], runs[2][1])),
            "same_record": again[0] == runs[0][0],
            # candidates near the pixel threshold may differ by a renderer's edge pixels
            "same_objects": len({o["object_id"] for o in runs[0][0]["objects"]}
                                ^ {o["object_id"] for o in ref[0]["objects"]}) <= 1,
            "mask_agree": float((runs[0][2] == ref[2]).mean()),
            "renders_differ": not np.array_equal(runs[0][1], ref[1])}
        for s in (egl, tiny, fresh):
            s.close()
    print(json.dumps(out))
""")


def test_egl_scenes_do_not_depend_on_earlier_scenes(tmp_path):
    # In a child process: the plugin may crash a process, and it must load before any body.
    r = subprocess.run([sys.executable, "-c", EGL_CHILD], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    result = json.loads(r.stdout.strip().splitlines()[-1])
    if "skip" in result:
        pytest.skip(f"EGL does not render here: {result['skip']}")
    for layout, got in result.items():
        # Without a fresh client a scene, textures and shadows came from earlier scenes.
        assert got["history_free"], layout
        assert got["same_record"] and got["same_objects"], layout
        assert got["mask_agree"] > 0.95, (layout, got)
        assert got["renders_differ"], layout  # byte identity holds per renderer, not across


def test_resume_and_merge_keep_one_renderer(tmp_path):
    args = ["--layout", "boxes", "--seed", "3", *SMALL]
    assert run_subprocess("--scenes", "1", "--out", "ds", *args, "--renderer", "tiny",
                          cwd=tmp_path).returncode == 0
    # auto resolves to the same renderer here: the run resumes, although the setting differs
    if choose_renderer("auto", "v2").renderer == "tiny":
        r = run_subprocess("--scenes", "2", "--out", "ds", *args, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    path = tmp_path / "ds" / "dataset.json"
    manifest = json.loads(path.read_text())
    manifest["render"]["renderer"] = "egl"  # as if made on a GPU machine
    path.write_text(json.dumps(manifest))
    r = run_subprocess("--scenes", "3", "--out", "ds", *args, "--renderer", "tiny",
                       cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "ds was rendered with renderer egl, this run renders with tiny" in r.stderr
    del manifest["render"]  # a manifest from before renderers were recorded: TinyRenderer
    path.write_text(json.dumps(manifest))
    r = run_subprocess("--scenes", "3", "--out", "ds", *args, "--renderer", "tiny",
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(path.read_text())["render"]["renderer"] == "tiny"

    from scenegen.merge import merge
    for k in (0, 1):
        assert run_subprocess("--scenes", "2", "--out", f"sh{k}", "--shard", f"{k}/2", *args,
                              "--renderer", "tiny", cwd=tmp_path).returncode == 0
    shard1 = tmp_path / "sh1" / "dataset.json"
    m = json.loads(shard1.read_text())
    m["render"]["renderer"] = "egl"
    shard1.write_text(json.dumps(m))
    with pytest.raises(ConfigError, match="rendered with renderer egl.*different renderers"):
        merge(tmp_path / "merged", [tmp_path / "sh0", tmp_path / "sh1"])
