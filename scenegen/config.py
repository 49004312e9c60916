"""Generator settings: one typed dataclass, loadable from TOML or YAML, strictly checked."""
from __future__ import annotations


import difflib
import tomllib
from dataclasses import dataclass, fields
from fractions import Fraction
from pathlib import Path

from .worlds import DEFAULT_WORLD

RENDERERS = ("auto", "tiny", "egl")  # scenegen/sim.py: choose_renderer; docs/rendering.md


class ConfigError(ValueError):
    """A bad setting; the message names the setting and what is allowed."""


@dataclass(frozen=True)
class GenConfig:
    """Everything that decides a dataset's content.  Two equal configs give identical datasets."""

    scenes: int = 300  # the README's main job; ~2 minutes on 2 cores
    layout: str = "boxes"  # PFN-PIC's top view is the standard benchmark
    seed: int = 0  # base seed; scene i draws from SeedSequence([seed, i])
    width: int = 640  # measured: 640x480 renders in ~135 ms with TinyRenderer
    height: int = 480
    box_objects: tuple[int, int] = (5, 40)  # mean ~22, close to PFN-PIC's 24 boxes an image
    # None: the world's default (scenegen/worlds.py).  v1: 2-5, as WRS-PV's 3.4 an image; v2:
    # 5-15, since the paper's rooms are cluttered and a target with no kin teaches little.
    room_objects: tuple[int, int] | None = None  # before occlusion culling
    room_sources: tuple[int, int] | None = None  # pieces of furniture in a room corner
    mixed_room_share: float = 0.5  # share of room scenes when layout = "mixed"
    min_visible: float = 0.25  # objects seen less than this are not candidates (occluded)
    splits: tuple[float, float, float] = (0.8, 0.1, 0.1)  # train/val/test
    settle_max_steps: int = 480  # cap: settling was measured at 384-1200 steps to full rest
    settle_speed: float = 5e-3  # m/s; below this every object counts as at rest
    shadows: bool | None = None  # None: the world's default; about 2x the render time (docs/rendering.md)
    world: str = DEFAULT_WORLD  # what scenes hold (scenegen/worlds.py); v1 is the world before v2
    # auto: EGL where a GPU renders it (checked in a child process), else TinyRenderer, the
    # reference; renders differ between the two, so byte identity holds per renderer.
    renderer: str = "auto"
    camera_noise: float = 0.0  # sensor noise sd in 8-bit levels, after rendering; 0 = off
    blur: float = 0.0  # Gaussian blur sd in pixels, before the noise; 0 = off; masks never

    def __post_init__(self) -> None:
        from .worlds import WORLDS
        if self.world not in WORLDS:
            raise ConfigError(f"world must be one of {', '.join(WORLDS)}, got {self.world!r}")
        world = WORLDS[self.world]
        for name in ("room_objects", "room_sources", "shadows"):
            if getattr(self, name) is None:  # frozen: fill the world's default once, here
                object.__setattr__(self, name, getattr(world, name))
        from .camera_effects import MAX_BLUR, MAX_NOISE, check_value
        for name, top, unit in (("camera_noise", MAX_NOISE, "8-bit levels"),
                                ("blur", MAX_BLUR, "pixels")):
            try:  # a number (or its text, from a flag) to a float, once, here
                object.__setattr__(self, name, check_value(name, getattr(self, name), top, unit))
            except ValueError as e:
                raise ConfigError(str(e)) from None
        check(self)

    def to_dict(self) -> dict:
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}



@dataclass(frozen=True)
class RunOptions:
    """How a run executes; none of this changes the dataset's content."""

    out: str = "dataset"
    workers: int = 0  # 0 = one per CPU core
    shard: tuple[int, int] | None = None  # (k, n): scenes with index % n == k
    previews: bool = False
    name: str | None = None  # dataset name in the manifest; defaults to the folder name


def _plain(v):
    return list(v) if isinstance(v, tuple) else v


def _range(name: str, v, lo: int, hi: int) -> None:
    if not (isinstance(v, tuple) and len(v) == 2 and all(isinstance(x, int) for x in v)):
        raise ConfigError(f"{name} must be a pair MIN-MAX of integers, got {v!r}")
    if not lo <= v[0] <= v[1] <= hi:
        raise ConfigError(f"{name} must satisfy {lo} <= MIN <= MAX <= {hi}, got {v[0]}-{v[1]}")


def check(cfg: GenConfig) -> None:
    from .layouts import LAYOUTS

    if not isinstance(cfg.scenes, int) or cfg.scenes < 1:
        raise ConfigError(f"scenes must be a positive integer, got {cfg.scenes!r}")
    if cfg.layout not in LAYOUTS:
        raise ConfigError(f"layout must be one of {', '.join(LAYOUTS)}, got {cfg.layout!r}")
    if not isinstance(cfg.seed, int) or cfg.seed < 0:
        raise ConfigError(f"seed must be a non-negative integer, got {cfg.seed!r}")
    for name in ("width", "height"):
        v = getattr(cfg, name)
        if not isinstance(v, int) or not 32 <= v <= 4096:
            raise ConfigError(f"{name} must be an integer from 32 to 4096 pixels, got {v!r}")
    _range("box_objects", cfg.box_objects, 1, 60)
    _range("room_objects", cfg.room_objects, 1, 20)
    _range("room_sources", cfg.room_sources, 2, 5)
    if not 0.0 <= cfg.mixed_room_share <= 1.0:
        raise ConfigError(f"mixed_room_share must lie in [0, 1], got {cfg.mixed_room_share}")
    if not 0.0 <= cfg.min_visible <= 1.0:
        raise ConfigError(f"min_visible must lie in [0, 1], got {cfg.min_visible}")
    if (len(cfg.splits) != 3 or any(s < 0 for s in cfg.splits)
            or abs(sum(cfg.splits) - 1.0) > 1e-9):
        raise ConfigError(f"splits must be three non-negative shares summing to 1, got {cfg.splits}")
    split_block(cfg.splits)
    if not isinstance(cfg.settle_max_steps, int) or not 10 <= cfg.settle_max_steps <= 100_000:
        raise ConfigError(f"settle_max_steps must be an integer from 10 to 100000, "
                          f"got {cfg.settle_max_steps!r}")
    if not cfg.settle_speed > 0:
        raise ConfigError(f"settle_speed must be positive, got {cfg.settle_speed}")
    if not isinstance(cfg.shadows, bool):
        raise ConfigError(f"shadows must be true or false, got {cfg.shadows!r}")
    if cfg.renderer not in RENDERERS:
        raise ConfigError(f"renderer must be one of {', '.join(RENDERERS)}, got {cfg.renderer!r}")


def split_block(splits) -> list[int]:
    """Scenes per split in each block of consecutive indices: (0.8, 0.1, 0.1) -> [8, 1, 1].

    Assigning splits block by block keeps the proportions exact for any dataset size that is a
    multiple of the block, and keeps a scene's split independent of how many scenes are asked for.
    """
    fracs = [Fraction(s).limit_denominator(1000) for s in splits]
    block = 1
    for f in fracs:
        block = block * f.denominator // _gcd(block, f.denominator)
    if block > 1000:
        raise ConfigError(f"splits {splits} need blocks of {block} scenes; use simpler shares")
    return [int(f * block) for f in fracs]


def _gcd(a: int, b: int) -> int:
    while b:
        a, b = b, a % b
    return a


# --------------------------------------------------------------------------- files

GEN_KEYS = {f.name for f in fields(GenConfig)}
RUN_KEYS = {"out", "workers", "shard", "previews", "name"}


def parse_range(text: str, name: str) -> tuple[int, int]:
    """'5-40' or '7' -> (5, 40) / (7, 7)."""
    try:
        parts = [int(p) for p in str(text).split("-")]
    except ValueError:
        raise ConfigError(f"{name} must look like MIN-MAX (e.g. 5-40), got {text!r}") from None
    if len(parts) == 1:
        parts = parts * 2
    if len(parts) != 2:
        raise ConfigError(f"{name} must look like MIN-MAX (e.g. 5-40), got {text!r}")
    return parts[0], parts[1]


def parse_shard(text: str) -> tuple[int, int]:
    try:
        k, n = (int(p) for p in str(text).split("/"))
    except ValueError:
        raise ConfigError(f"--shard must look like K/N (e.g. 0/4), got {text!r}") from None
    if n < 1 or not 0 <= k < n:
        raise ConfigError(f"--shard K/N needs 0 <= K < N, got {text!r}")
    return k, n


def load_file(path: str | Path) -> dict:
    """Read a TOML or YAML settings file; unknown keys are errors that name the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ConfigError(f"cannot read config file {path}: {e.strerror}") from None
    try:
        if path.suffix == ".toml":
            data = tomllib.loads(text)
        elif path.suffix in (".yaml", ".yml"):
            import yaml
            data = yaml.safe_load(text) or {}
        else:
            raise ConfigError(f"config file {path} must end in .toml, .yaml or .yml")
    except (tomllib.TOMLDecodeError, ImportError) as e:
        raise ConfigError(f"config file {path} is not valid: {e}") from None
    except Exception as e:  # yaml.YAMLError has no common import-free base
        if type(e).__module__.startswith("yaml"):
            raise ConfigError(f"config file {path} is not valid YAML: {e}") from None
        raise
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a table of settings")
    data = {k.replace("-", "_"): v for k, v in data.items()}
    for key in data:
        if key not in GEN_KEYS | RUN_KEYS:
            near = difflib.get_close_matches(key, sorted(GEN_KEYS | RUN_KEYS), n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise ConfigError(f"config file {path}: unknown setting '{key}'{hint}; known: "
                              f"{', '.join(sorted(GEN_KEYS | RUN_KEYS))}")
    return data


def normalise(values: dict) -> dict:
    """Coerce file or CLI values to the dataclass's types (lists to tuples, 'a-b' to ranges)."""
    out = dict(values)
    for key in ("box_objects", "room_objects", "room_sources"):
        if key in out and not isinstance(out[key], tuple):
            v = out[key]
            out[key] = tuple(v) if isinstance(v, list) else parse_range(v, key)
    if "splits" in out:
        out["splits"] = tuple(float(x) for x in out["splits"])
    if "shard" in out and isinstance(out["shard"], str):
        out["shard"] = parse_shard(out["shard"])
    return out


def build(values: dict) -> tuple[GenConfig, RunOptions]:
    values = normalise(values)
    gen = {k: v for k, v in values.items() if k in GEN_KEYS}
    run = {k: v for k, v in values.items() if k in RUN_KEYS}
    try:
        cfg = GenConfig(**gen)
    except TypeError as e:
        raise ConfigError(str(e)) from None
    workers = run.get("workers", 0)
    if not isinstance(workers, int) or workers < 0:
        raise ConfigError(f"workers must be a non-negative integer, got {workers!r}")
    return cfg, RunOptions(**run)


def from_manifest(config: dict) -> GenConfig:
    """The GenConfig stored in a manifest (used by resume and merge)."""
    unknown = set(config) - GEN_KEYS
    if unknown:
        raise ConfigError(f"manifest config has settings this scenegen does not know: "
                          f"{', '.join(sorted(unknown))}")
    # Manifests written before worlds existed hold no world: they were made in v1.
    return GenConfig(**{"world": "v1", **normalise(config)})
