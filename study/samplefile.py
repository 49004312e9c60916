"""The study-sample file format, kept free of pandas so that annotate can read it."""
from __future__ import annotations

import json
from pathlib import Path

from scenegen.dataset import DatasetError

FORMAT = "fetchlab-study-sample/1"


def read_sample(path: str | Path) -> dict:
    """The sample written by ``study sample``; a clear error for anything else."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DatasetError(path, f"cannot read a study sample: {e}") from e
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DatasetError(path, f"not a study sample (expected format {FORMAT!r})")
    for key in ("items", "practice"):
        v = data.get(key)
        if not isinstance(v, list) or not all(isinstance(i, str) for i in v):
            raise DatasetError(path, f"field {key!r} must be a list of instruction ids")
    if not isinstance(data.get("name"), str) or not data["name"]:
        raise DatasetError(path, "field 'name' must be a non-empty string")
    if data.get("split") not in ("train", "val", "test"):
        raise DatasetError(path, f"field 'split' must be train, val or test, got {data.get('split')!r}")
    if not isinstance(data.get("seed"), int) or isinstance(data.get("seed"), bool):
        raise DatasetError(path, f"field 'seed' must be an integer, got {data.get('seed')!r}")
    if not data["items"]:
        raise DatasetError(path, "the sample has no items")
    if len(set(data["items"]) | set(data["practice"])) != len(data["items"]) + len(data["practice"]):
        raise DatasetError(path, "an instruction id appears twice in items/practice")
    return data
