"""Which model a predictions file came from: the scenes a run trained on (recorded in its
checkpoint by ``mtcm train``) and the sidecar ``predictions/<run>.json`` that ``mtcm predict``
writes beside ``predictions/<run>.jsonl`` (docs/dataset-format.md).  ``study report`` reads the
sidecar to name each run's checkpoint and to refuse a run scored on its own training scenes."""
from __future__ import annotations

import datetime as dt
from pathlib import Path

from scenegen.dataset import Dataset, DatasetError, write_json_atomic
from scenegen.identity import file_sha256, ids_sha256, scene_fingerprint, software

SIDECAR_FORMAT = "fetchlab-prediction-run/1"


def _entry(name, path, scenes: dict | None, how: str) -> dict:
    return {"name": name, "path": str(path), "split": "train", "recorded": how,
            "scene_count": None if scenes is None else len(scenes),
            "scene_ids_sha256": None if scenes is None else ids_sha256(scenes),
            "scenes": scenes}


def trained_on(roots, sets) -> list[dict]:
    """Per training dataset, at train time: its name and path, and the fingerprint of every scene
    of its train split that a training sample uses (``{scene_id: fingerprint}``)."""
    out = []
    for root, fs in zip(roots, sets):
        scenes = {s.scene["scene_id"]: s.scene for s in fs.samples("train")}
        out.append(_entry(fs.store.ds.manifest.get("name"), Path(root).resolve(),
                          {k: scene_fingerprint(v) for k, v in sorted(scenes.items())},
                          "checkpoint"))
    return out


def recomputed(roots) -> list[dict]:
    """The same for a checkpoint written before fetchlab recorded it: the train split of each
    dataset the checkpoint names, read now (so it is right only if the dataset is unchanged);
    a dataset no longer there is recorded with ``scenes: null``."""
    out = []
    for root in roots:
        try:
            ds = Dataset(root)
            index = ds.scene_index()
            used = {r["scene_id"] for r in ds.instructions() if r.get("split") == "train"}
            scenes = {k: scene_fingerprint(index[k]) for k in sorted(used) if k in index}
            out.append(_entry(ds.manifest.get("name"), Path(root).resolve(), scenes,
                              "recomputed at predict time from the dataset's train split"))
        except (DatasetError, OSError, KeyError):
            out.append(_entry(None, root, None, "unknown: the training dataset is not readable"))
    return out


def sidecar(checkpoint, ck: dict, cfg, tcfg, root, run: str, split: str | None,
            n: int) -> dict:
    """The record written to ``predictions/<run>.json``."""
    history = ck.get("history") or []
    train = ck.get("trained_on") or recomputed(ck.get("datasets") or [])
    return {"format": SIDECAR_FORMAT, "run": run,
            "created": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "checkpoint": {"path": str(Path(checkpoint).resolve()),
                           "sha256": file_sha256(checkpoint)},
            "variant": cfg.variant, "seed": tcfg.seed,
            # The checkpoint's digest does not cover the vision weights it points to.
            "vision": {"backbone": tcfg.backbone, "adapted": bool(tcfg.adapt_vision),
                       "weights": ({"path": str(Path(tcfg.vision_weights).resolve()),
                                    "sha256": file_sha256(tcfg.vision_weights)}
                                   if tcfg.vision_weights else None)},
            "epoch": int(ck.get("epoch", len(history) - 1)) + 1,
            "epochs_trained": len(history), "epochs_max": tcfg.epochs,
            "best_val_top1": ck.get("best"),
            "dataset": {"name": Dataset(root).manifest.get("name"),
                        "path": str(Path(root).resolve())},
            "split": split or "all", "predictions": n, "training": train, **software()}


def write_sidecar(root, run: str, record: dict) -> Path:
    path = Path(root) / "predictions" / f"{run}.json"
    write_json_atomic(path, record)
    return path
