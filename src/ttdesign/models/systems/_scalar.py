"""Helpers for code that runs with double and AutoDiffXd scalars."""

from __future__ import annotations

import math
from typing import Any

from pydrake.autodiffutils import AutoDiffXd

__all__ = ["SCALARS", "is_autodiff", "quantize", "value_of"]


def is_autodiff(x: Any) -> bool:
    return isinstance(x, AutoDiffXd)


def value_of(x: Any) -> float:
    """The float value of a double or AutoDiffXd scalar."""
    return x.value() if isinstance(x, AutoDiffXd) else float(x)


def quantize(x: Any, step: float) -> Any:
    """Round ``x`` to a multiple of ``step`` (no rounding for step <= 0).

    For AutoDiffXd the rounding error is added as a constant, so the derivative is one: the
    small-signal model of a quantizer is a unit gain plus quantization noise.
    """
    if step <= 0.0:
        return x
    v = value_of(x)
    return x + (step * math.floor(v / step + 0.5) - v)


#: Scalar types of the ttdesign systems: double for simulation, AutoDiffXd for linearization.
#: (Not symbolic Expression: the systems branch on values, so Drake's symbolic sparsity
#: analysis would fail; with this list Drake assumes direct feedthrough where declared.)
SCALARS = [float, AutoDiffXd]
