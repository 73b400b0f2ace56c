"""The trained model file: the 8 O_k-GMMs and how they were made (JSON, versioned).

``{"format": "navaid-gmm-recognizer", "version": 1, "command": "navaid gmm train ...",
"created": ISO time, "training": {...}, "gmms": {class: ObjectGMM.to_json()}}``. The model that
ships with the plugin is ``model.json`` beside this module.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path

from .gmm import CLASSES, ObjectGMM, PlaneClassifier

__all__ = ["FORMAT", "VERSION", "SHIPPED_MODEL", "save_model", "load_model", "load_metadata"]

FORMAT = "navaid-gmm-recognizer"
VERSION = 1
SHIPPED_MODEL = Path(__file__).with_name("model.json")


def save_model(path: str | Path, gmms: dict[str, ObjectGMM], command: str, training: dict) -> Path:
    """Write the model; ``command`` is the command line that made it, ``training`` what it
    was trained on (seeds, scenes, modes, vector counts, M per class)."""
    path = Path(path)
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "command": command,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "training": training,
        "gmms": {c: gmms[c].to_json() for c in CLASSES},
    }
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def load_metadata(path: str | Path = SHIPPED_MODEL) -> dict:
    """The model file without its GMM parameters."""
    doc = _read(path)
    doc.pop("gmms")
    return doc


def _read(path: str | Path) -> dict:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read GMM model {path}: {exc}") from None
    if doc.get("format") != FORMAT:
        raise ValueError(f"{path} is not a {FORMAT} model")
    if doc.get("version") != VERSION:
        raise ValueError(f"{path}: model version {doc.get('version')} (this navaid reads version {VERSION}); retrain with `navaid gmm train`")
    return doc


def load_model(path: str | Path = SHIPPED_MODEL) -> PlaneClassifier:
    """The GMM-PC stored in ``path`` (default: the shipped model)."""
    doc = _read(path)
    return PlaneClassifier({c: ObjectGMM.from_json(g) for c, g in doc["gmms"].items()})
