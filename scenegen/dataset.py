"""The on-disk dataset contract (DESIGN.md section 2, format version 1).

This module is the only code in fetchlab that opens dataset files. It is pure Python (no PyBullet,
no numpy) so that annotate, model and study can import it cheaply.

Writes are crash-safe: whole files are replaced atomically (temp file, fsync, rename) and JSONL
files grow one complete line at a time.  A reader that finds a torn last line (a run killed in the
middle of a write) reports it; ``repair_torn_tail`` removes it when a run resumes.

Every validation error names the file, the line and the field, e.g.
``scenes.jsonl:17: field 'objects[2].bbox': x + w = 655.0 exceeds image width 640``.
"""
from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

FORMAT_VERSION = 1
MANIFEST = "dataset.json"
SCENES = "scenes.jsonl"
INSTRUCTIONS = "instructions.jsonl"
TRIALS = "trials.jsonl"
PREDICTIONS_DIR = "predictions"
SPLITS = ("train", "val", "test")
SOURCE_IDS_BOXES = ("tl", "tr", "bl", "br")


class DatasetError(ValueError):
    """A contract violation, located as precisely as possible."""

    def __init__(self, path: str | os.PathLike, message: str, line: int | None = None,
                 field: str | None = None):
        self.path, self.line, self.field, self.message = str(path), line, field, message
        where = self.path if line is None else f"{self.path}:{line}"
        what = f"field '{field}': {message}" if field else message
        super().__init__(f"{where}: {what}")


# --------------------------------------------------------------------------- atomic writes

def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Replace ``path`` with ``data`` so that readers see the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def dumps_line(record: dict) -> str:
    """The one canonical serialisation, so equal records give byte-identical files."""
    return json.dumps(record, ensure_ascii=False, sort_keys=True, separators=(",", ":"),
                      allow_nan=False) + "\n"


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    text = json.dumps(obj, ensure_ascii=False, indent=2, sort_keys=True, allow_nan=False) + "\n"
    atomic_write_bytes(path, text.encode("utf-8"))


def write_jsonl_atomic(path: str | os.PathLike, records: Iterable[dict], kind: str) -> None:
    """Validate every record, then replace the whole file atomically."""
    validate = VALIDATORS[kind]
    lines = []
    for n, rec in enumerate(records, 1):
        validate(rec, Path(path).name, n)
        lines.append(dumps_line(rec))
    atomic_write_bytes(path, "".join(lines).encode("utf-8"))


class JsonlAppender:
    """Appends validated records one complete line at a time (flush + fsync per line).

    A process killed while appending leaves at most one torn last line, which
    ``repair_torn_tail`` removes before the next run appends again.
    """

    def __init__(self, path: str | os.PathLike, kind: str, fsync: bool = True):
        self.path = Path(path)
        self.validate = VALIDATORS[kind]
        self.fsync = fsync
        self.path.parent.mkdir(parents=True, exist_ok=True)
        repair_torn_tail(self.path)
        self._f = open(self.path, "ab")

    def append(self, record: dict) -> None:
        self.validate(record, self.path.name, None)
        self._f.write(dumps_line(record).encode("utf-8"))
        self._f.flush()
        if self.fsync:
            os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> "JsonlAppender":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def repair_torn_tail(path: str | os.PathLike) -> bool:
    """Cut a last line that has no newline (a write interrupted by a kill). True if it cut."""
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return False
    with open(path, "rb+") as f:
        f.seek(-1, os.SEEK_END)
        if f.read(1) == b"\n":
            return False
        f.seek(0)
        data = f.read()
        keep = data.rfind(b"\n") + 1
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    return True


# --------------------------------------------------------------------------- reading

def iter_jsonl(path: str | os.PathLike, kind: str, allow_torn_tail: bool = False
               ) -> Iterator[tuple[int, dict]]:
    """Yield (line number, record) for each valid record; raise DatasetError on the first bad one."""
    path = Path(path)
    validate = VALIDATORS[kind]
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DatasetError(path, "file is missing") from None
    if raw and not raw.endswith(b"\n"):
        if not allow_torn_tail:
            n = raw.count(b"\n") + 1
            raise DatasetError(path.name, "last line is incomplete (no newline): the writer was "
                               "interrupted; rerun the generator to resume and repair it", n)
        raw = raw[: raw.rfind(b"\n") + 1]
    for n, line in enumerate(raw.split(b"\n")[:-1] if raw else [], 1):
        if not line.strip():
            raise DatasetError(path.name, "blank line", n)
        try:
            rec = json.loads(line.decode("utf-8"))
        except UnicodeDecodeError as e:
            raise DatasetError(path.name, f"not UTF-8 ({e.reason} at byte {e.start})", n) from None
        except json.JSONDecodeError as e:
            raise DatasetError(path.name, f"not valid JSON ({e.msg} at column {e.colno})", n) from None
        validate(rec, path.name, n)
        yield n, rec


def read_jsonl(path: str | os.PathLike, kind: str, allow_torn_tail: bool = False) -> list[dict]:
    return [rec for _, rec in iter_jsonl(path, kind, allow_torn_tail)]


def read_manifest(root: str | os.PathLike) -> dict:
    path = Path(root) / MANIFEST
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DatasetError(path, "no manifest: this folder is not a fetchlab dataset") from None
    try:
        manifest = json.loads(text)
    except json.JSONDecodeError as e:
        raise DatasetError(path, f"not valid JSON ({e.msg} at line {e.lineno})") from None
    validate_manifest(manifest, path)
    return manifest


# --------------------------------------------------------------------------- field checks

class _Where:
    def __init__(self, file: str, line: int | None):
        self.file, self.line = file, line

    def fail(self, field: str, message: str):
        raise DatasetError(self.file, message, self.line, field)


def _need(rec: dict, key: str, types, w: _Where, prefix: str = "", nullable: bool = False):
    field = f"{prefix}{key}"
    if not isinstance(rec, dict):
        w.fail(prefix.rstrip(".") or "<record>", f"expected an object, got {type(rec).__name__}")
    if key not in rec:
        w.fail(field, "is missing")
    value = rec[key]
    if value is None and nullable:
        return None
    if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        w.fail(field, f"expected {_tname(types)}, got a boolean")
    if not isinstance(value, types):
        w.fail(field, f"expected {_tname(types)}, got {type(value).__name__} {value!r:.40}")
    if isinstance(value, str) and not value.strip() and key.endswith("_id"):
        w.fail(field, "is empty")
    return value


def _tname(types) -> str:
    types = types if isinstance(types, tuple) else (types,)
    names = {int: "an integer", float: "a number", str: "a string", list: "a list",
             dict: "an object", bool: "a boolean"}
    return " or ".join(names.get(t, t.__name__) for t in types)


NUM = (int, float)


def _bbox(value, field: str, w: _Where, width: int | None = None, height: int | None = None):
    if not (isinstance(value, list) and len(value) == 4
            and all(isinstance(v, NUM) and not isinstance(v, bool) for v in value)):
        w.fail(field, f"expected [x, y, w, h] of 4 numbers, got {value!r:.60}")
    x, y, bw, bh = value
    if bw <= 0 or bh <= 0:
        w.fail(field, f"width and height must be positive, got w={bw} h={bh}")
    if x < 0 or y < 0:
        w.fail(field, f"starts outside the image at x={x} y={y}")
    if width is not None and x + bw > width + 1e-6:
        w.fail(field, f"x + w = {x + bw} exceeds image width {width}")
    if height is not None and y + bh > height + 1e-6:
        w.fail(field, f"y + h = {y + bh} exceeds image height {height}")


def _floats(value, n: int, field: str, w: _Where):
    if not (isinstance(value, list) and len(value) == n
            and all(isinstance(v, NUM) and not isinstance(v, bool) for v in value)):
        w.fail(field, f"expected a list of {n} numbers")


def _timestamp(value: str, field: str, w: _Where):
    from datetime import datetime
    try:
        datetime.fromisoformat(value.replace("Z", "+00:00"))
    except ValueError:
        w.fail(field, f"not an ISO 8601 timestamp: {value!r:.40}")


def validate_scene(rec: dict, file: str = SCENES, line: int | None = None) -> None:
    w = _Where(file, line)
    sid = _need(rec, "scene_id", str, w)
    _need(rec, "seed", int, w)
    _need(rec, "layout", str, w)
    split = _need(rec, "split", str, w)
    if split not in SPLITS:
        w.fail("split", f"must be one of {', '.join(SPLITS)}, got {split!r}")
    image = _need(rec, "image", str, w)
    if image != f"images/{sid}.png":
        w.fail("image", f"must be 'images/{sid}.png', got {image!r}")
    if "mask" in rec and rec["mask"] != f"masks/{sid}.png":
        w.fail("mask", f"must be 'masks/{sid}.png', got {rec['mask']!r}")
    width = _need(rec, "width", int, w)
    height = _need(rec, "height", int, w)
    if width <= 0 or height <= 0:
        w.fail("width", f"image size must be positive, got {width}x{height}")
    cam = _need(rec, "camera", dict, w)
    _floats(_need(cam, "view", list, w, "camera."), 16, "camera.view", w)
    _floats(_need(cam, "projection", list, w, "camera."), 16, "camera.projection", w)
    sources = _need(rec, "sources", list, w)
    if not sources:
        w.fail("sources", "a scene needs at least one source")
    source_ids = set()
    for i, src in enumerate(sources):
        p = f"sources[{i}]."
        src_id = _need(src, "source_id", str, w, p)
        if src_id in source_ids:
            w.fail(p + "source_id", f"duplicate source id {src_id!r}")
        source_ids.add(src_id)
        _need(src, "name", str, w, p)
        _need(src, "kind", str, w, p)
        _bbox(_need(src, "bbox", list, w, p), p + "bbox", w, width, height)
    object_ids = set()
    for key in ("objects", "occluded"):
        if key == "occluded" and key not in rec:
            continue
        for i, obj in enumerate(_need(rec, key, list, w)):
            p = f"{key}[{i}]."
            oid = _need(obj, "object_id", str, w, p)
            if oid in object_ids:
                w.fail(p + "object_id", f"duplicate object id {oid!r}")
            object_ids.add(oid)
            for k in ("category", "color", "size", "asset"):
                _need(obj, k, str, w, p)
            src_id = _need(obj, "source_id", str, w, p)
            if src_id not in source_ids:
                w.fail(p + "source_id", f"{src_id!r} is not one of this scene's sources "
                       f"({', '.join(sorted(source_ids))})")
            bbox = _need(obj, "bbox", list, w, p, nullable=key == "occluded")
            if bbox is not None:
                _bbox(bbox, p + "bbox", w, width, height)
            vf = _need(obj, "visible_fraction", NUM, w, p)
            if not 0.0 <= vf <= 1.0:
                w.fail(p + "visible_fraction", f"must lie in [0, 1], got {vf}")
            _floats(_need(obj, "position", list, w, p), 3, p + "position", w)


def validate_instruction(rec: dict, file: str = INSTRUCTIONS, line: int | None = None) -> None:
    w = _Where(file, line)
    for k in ("instruction_id", "scene_id", "target_id", "source_id", "origin", "annotator"):
        _need(rec, k, str, w)
    text = _need(rec, "text", str, w)
    if not text.strip():
        w.fail("text", "is empty")
    tags = _need(rec, "tags", list, w)
    if not all(isinstance(t, str) for t in tags):
        w.fail("tags", "must be a list of strings")
    _timestamp(_need(rec, "created_at", str, w), "created_at", w)
    split = _need(rec, "split", str, w)
    if split not in SPLITS:
        w.fail("split", f"must be one of {', '.join(SPLITS)}, got {split!r}")


def validate_trial(rec: dict, file: str = TRIALS, line: int | None = None) -> None:
    w = _Where(file, line)
    for k in ("trial_id", "session_id", "participant", "instruction_id", "scene_id"):
        _need(rec, k, str, w)
    _need(rec, "chosen_target_id", str, w, nullable=True)
    _need(rec, "correct", bool, w)
    rt = _need(rec, "rt_ms", NUM, w)
    if rt < 0:
        w.fail("rt_ms", f"must not be negative, got {rt}")
    _need(rec, "practice", bool, w)
    _timestamp(_need(rec, "created_at", str, w), "created_at", w)


def validate_prediction(rec: dict, file: str = "predictions", line: int | None = None) -> None:
    w = _Where(file, line)
    for k in ("instruction_id", "scene_id", "run", "predicted_target_id", "predicted_source_id"):
        _need(rec, k, str, w)
    scores = _need(rec, "scores", dict, w)
    for oid, s in scores.items():
        if not isinstance(s, NUM) or isinstance(s, bool):
            w.fail(f"scores.{oid}", f"expected a number, got {s!r:.30}")


VALIDATORS: dict[str, Callable[[dict, str, int | None], None]] = {
    "scene": validate_scene,
    "instruction": validate_instruction,
    "trial": validate_trial,
    "prediction": validate_prediction,
}


def validate_manifest(m: dict, path: str | os.PathLike = MANIFEST) -> None:
    w = _Where(str(path), None)
    if not isinstance(m, dict):
        w.fail("<manifest>", "expected a JSON object")
    version = _need(m, "format_version", int, w)
    if version != FORMAT_VERSION:
        w.fail("format_version", f"this fetchlab reads format {FORMAT_VERSION}, got {version}")
    _need(m, "name", str, w)
    _timestamp(_need(m, "created", str, w), "created", w)
    gen = _need(m, "generator", dict, w)
    _need(gen, "name", str, w, "generator.")
    _need(gen, "version", str, w, "generator.")
    _need(m, "config", dict, w)
    _need(m, "base_seed", int, w)
    counts = _need(m, "counts", dict, w)
    _need(counts, "scenes", int, w, "counts.")
    vocab = _need(m, "vocabularies", dict, w)
    for k in ("categories", "colors"):
        _need(vocab, k, list, w, "vocabularies.")
    splits = _need(m, "splits", dict, w)
    for k, v in splits.items():
        if k not in SPLITS or not isinstance(v, int) or isinstance(v, bool):
            w.fail(f"splits.{k}", f"split sizes must map {'/'.join(SPLITS)} to integers")


# --------------------------------------------------------------------------- the folder

@dataclass
class Dataset:
    """A dataset folder.  ``Dataset(root).scenes()`` and friends validate as they read."""

    root: Path

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(self.root, "dataset folder does not exist")

    @property
    def manifest(self) -> dict:
        return read_manifest(self.root)

    def scenes(self) -> list[dict]:
        return read_jsonl(self.root / SCENES, "scene")

    def scene_index(self) -> dict[str, dict]:
        return {s["scene_id"]: s for s in self.scenes()}

    def image_path(self, scene: dict) -> Path:
        return self.root / scene["image"]

    def instructions(self) -> list[dict]:
        path = self.root / INSTRUCTIONS
        return read_jsonl(path, "instruction") if path.exists() else []

    def trials(self) -> list[dict]:
        path = self.root / TRIALS
        return read_jsonl(path, "trial") if path.exists() else []

    def prediction_runs(self) -> list[str]:
        folder = self.root / PREDICTIONS_DIR
        return sorted(p.stem for p in folder.glob("*.jsonl")) if folder.is_dir() else []

    def predictions(self, run: str) -> list[dict]:
        return read_jsonl(self.root / PREDICTIONS_DIR / f"{run}.jsonl", "prediction")

    def write_manifest(self, manifest: dict) -> None:
        validate_manifest(manifest, self.root / MANIFEST)
        write_json_atomic(self.root / MANIFEST, manifest)

    def write_scenes(self, scenes: Iterable[dict]) -> None:
        write_jsonl_atomic(self.root / SCENES, scenes, "scene")

    def write_instructions(self, records: Iterable[dict]) -> None:
        write_jsonl_atomic(self.root / INSTRUCTIONS, records, "instruction")

    def write_trials(self, records: Iterable[dict]) -> None:
        write_jsonl_atomic(self.root / TRIALS, records, "trial")

    def write_predictions(self, run: str, records: Iterable[dict]) -> None:
        write_jsonl_atomic(self.root / PREDICTIONS_DIR / f"{run}.jsonl", records, "prediction")


# --------------------------------------------------------------------------- whole-folder check

def png_size(path: str | os.PathLike) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk, without decoding the image."""
    with open(path, "rb") as f:
        head = f.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise DatasetError(path, "not a PNG image (bad signature or header)")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def validate_dataset(root: str | os.PathLike, check_images: bool = True,
                     max_errors: int = 50) -> list[str]:
    """Check a whole folder against the contract; return the violations (empty when valid).

    Record-level checks stop at the first bad line of a file (later lines may be shifted garbage);
    cross-record checks (unique ids, references, counts, images) report every violation found.
    """
    root = Path(root)
    errors: list[str] = []

    def err(e: DatasetError | str) -> None:
        if len(errors) < max_errors:
            errors.append(str(e))

    try:
        manifest = read_manifest(root)
    except DatasetError as e:
        return [str(e)]
    try:
        scenes = list(iter_jsonl(root / SCENES, "scene"))
    except DatasetError as e:
        return [str(e)]
    seen: dict[str, int] = {}
    splits = {s: 0 for s in SPLITS}
    objects: dict[str, set[str]] = {}
    for n, sc in scenes:
        sid = sc["scene_id"]
        if sid in seen:
            err(DatasetError(SCENES, f"duplicate scene id {sid!r} (first on line {seen[sid]})", n,
                             "scene_id"))
        seen[sid] = n
        splits[sc["split"]] += 1
        objects[sid] = {o["object_id"] for o in sc["objects"]}
        if check_images:
            for key in ("image", "mask"):
                if key in sc:
                    _check_png(root, sc, key, n, err)
    count = manifest["counts"]["scenes"]
    if count != len(scenes):
        err(DatasetError(MANIFEST, f"says {count} scenes, {SCENES} has {len(scenes)}",
                         field="counts.scenes"))
    for split, size in manifest["splits"].items():
        if splits.get(split) != size:
            err(DatasetError(MANIFEST, f"says {size} {split} scenes, {SCENES} has "
                             f"{splits.get(split)}", field=f"splits.{split}"))
    _check_refs(root, objects, err)
    return errors


def _check_png(root: Path, sc: dict, key: str, n: int, err) -> None:
    img = root / sc[key]
    if not img.exists():
        err(DatasetError(SCENES, f"{key} {sc[key]} is missing", n, key))
        return
    try:
        size = png_size(img)
    except DatasetError as e:
        err(e)
        return
    if size != (sc["width"], sc["height"]):
        err(DatasetError(SCENES, f"{sc[key]} is {size[0]}x{size[1]}, the record says "
                         f"{sc['width']}x{sc['height']}", n, key))


def _check_refs(root: Path, objects: dict[str, set[str]], err) -> None:
    instruction_ids: set[str] = set()
    if (root / INSTRUCTIONS).exists():
        try:
            for n, ins in iter_jsonl(root / INSTRUCTIONS, "instruction"):
                if ins["instruction_id"] in instruction_ids:
                    err(DatasetError(INSTRUCTIONS, f"duplicate id {ins['instruction_id']!r}", n,
                                     "instruction_id"))
                instruction_ids.add(ins["instruction_id"])
                if ins["scene_id"] not in objects:
                    err(DatasetError(INSTRUCTIONS, f"unknown scene {ins['scene_id']!r}", n,
                                     "scene_id"))
                elif ins["target_id"] not in objects[ins["scene_id"]]:
                    err(DatasetError(INSTRUCTIONS, f"{ins['target_id']!r} is not a candidate of "
                                     f"scene {ins['scene_id']}", n, "target_id"))
        except DatasetError as e:
            err(e)
    for name, kind, path in [(TRIALS, "trial", root / TRIALS)] + [
            (f"{PREDICTIONS_DIR}/{p.name}", "prediction", p)
            for p in sorted((root / PREDICTIONS_DIR).glob("*.jsonl"))]:
        if not path.exists():
            continue
        try:
            for n, rec in iter_jsonl(path, kind):
                if rec["instruction_id"] not in instruction_ids:
                    err(DatasetError(name, f"unknown instruction {rec['instruction_id']!r}", n,
                                     "instruction_id"))
                if rec["scene_id"] not in objects:
                    err(DatasetError(name, f"unknown scene {rec['scene_id']!r}", n, "scene_id"))
        except DatasetError as e:
            err(e)
