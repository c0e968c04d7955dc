"""The paper's reference values, as ttdesign's own copy (``data/paper_reference.toml``)."""

from __future__ import annotations

import functools
import importlib.resources
import tomllib
from typing import Any

__all__ = ["reference"]


@functools.cache
def reference() -> dict[str, Any]:
    """The reference tables, keyed by table (``table3``, ``fig3``, ``table10``...); file units."""
    text = (importlib.resources.files("ttdesign") / "data" / "paper_reference.toml").read_text()
    return tomllib.loads(text)
