"""Strict JSON (RFC 8259: no NaN or infinity) of any result: what ``--json`` prints and the
JSON files the report writes. Light to import: the command line's ``--json`` needs nothing else."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

__all__ = ["json_text"]


def _plain(value: Any, where: str, reasons: dict[str, str]) -> Any:
    """``value`` as plain JSON types; a NaN or infinity becomes None, its reason noted."""

    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # a NumPy array or scalar, as Python's
        value = value.tolist()
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        x = float(value)
        if math.isfinite(x):
            return x
        reasons[where or "value"] = "not a number (no estimate)" if x != x else f"{'+' if x > 0 else '-'}infinite"
        return None
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{where}.{k}" if where else str(k), reasons) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]", reasons) for i, v in enumerate(value)]
    if value is None or isinstance(value, str):
        return value
    return str(value)


def json_text(data: Any) -> str:
    """Strict JSON of ``data`` (plain floats, no NaN or infinity): each non-finite number is
    ``null``, and ``null_reasons`` (for a table) maps its place to why."""
    reasons: dict[str, str] = {}
    plain = _plain(data, "", reasons)
    if reasons and isinstance(plain, dict):
        plain["null_reasons"] = reasons
    return json.dumps(plain, indent=2, allow_nan=False) + "\n"
