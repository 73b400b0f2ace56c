"""Conversion of state values to JSON-ready data (for state.jsonl, report.json, MCAP)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "from_jsonable", "decode_state_fields"]

#: Arrays larger than this are images, not state: they are left out of JSON.
MAX_ARRAY_ELEMENTS = 4096


def _float(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _finite_only(data: Any) -> Any:
    if isinstance(data, list):
        return [_finite_only(v) for v in data]
    return _float(data) if isinstance(data, float) else data


def to_jsonable(value: Any) -> Any:
    """Plain JSON data for ``value``.

    numpy arrays become nested lists (None for NaN/inf; arrays above 4096 elements, i.e. images,
    become None); dataclasses become dicts of their fields (or ``to_json()`` when defined);
    pydantic models are dumped; Paths become strings.
    """
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, np.ndarray):
        if value.size > MAX_ARRAY_ELEMENTS:
            return None
        if value.dtype.kind in "fc" and not np.isfinite(value).all():
            return _finite_only(value.tolist())
        return value.tolist()
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    to_json = getattr(value, "to_json", None)
    if callable(to_json):
        return to_jsonable(to_json())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    dump = getattr(value, "model_dump", None)
    if callable(dump):
        return to_jsonable(dump(mode="json"))
    return repr(value)


def _none_to_nan(data: Any) -> Any:
    if isinstance(data, list):
        return [_none_to_nan(v) for v in data]
    return np.nan if data is None else data


def _array(value: Any) -> np.ndarray:
    """float64 array of JSON data in which None stood for NaN."""
    return np.asarray(_none_to_nan(value), dtype=np.float64)


def _field_is_array(annotation: Any) -> bool:
    return "ndarray" in str(annotation)


def from_jsonable(cls: type, data: Any) -> Any:
    """Rebuild a state dataclass (``Guidance``, ``Floor``, ...) from :func:`to_jsonable` output:
    fields annotated as numpy arrays become float64 arrays; unknown keys are ignored."""
    if data is None:
        return None
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value = data[f.name]
        if _field_is_array(f.type) and value is not None:
            value = _array(value)
        kwargs[f.name] = value
    return cls(**kwargs)


def decode_state_fields(record: dict[str, Any]) -> dict[str, Any]:
    """Typed values of the state fields in a state.jsonl-style record (other keys are skipped)."""
    from .state import STATE_FIELD_TYPES

    out: dict[str, Any] = {}
    for name, kind in STATE_FIELD_TYPES.items():
        value = record.get(name)
        if value is None:
            continue
        if kind is np.ndarray:
            out[name] = _array(value)
        elif isinstance(kind, list):
            out[name] = [from_jsonable(kind[0], v) for v in value]
        else:
            out[name] = from_jsonable(kind, value)
    return out
