"""Helpers for code that runs with double, AutoDiffXd and symbolic scalars.

A component's equations are written once, as functions of its scalar type, over the small
namespace of operations :func:`math_for` picks for a value: :data:`FLOAT` (Python floats, what
the reference systems simulate), :data:`AUTODIFF` (what linearization differentiates) and
:data:`SYMBOLIC` (Drake ``Expression``: what the fast forms compile into C++). The three differ
only where a scalar type must: a branch on a value (Python ``if`` for numbers,
``if_then_else`` for expressions) and a quantizer (unit slope under AutoDiffXd, the
small-signal model; ``floor`` otherwise).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pydrake.symbolic as sym
from pydrake.autodiffutils import AutoDiffXd

__all__ = ["AUTODIFF", "FLOAT", "SCALARS", "SYMBOLIC", "ScalarMath", "is_autodiff", "math_for", "quantize", "value_of"]


def is_autodiff(x: Any) -> bool:
    """Whether ``x`` is an AutoDiffXd scalar.

    Parameters
    ----------
    x : Any
        A scalar.

    Returns
    -------
    bool
        True for an AutoDiffXd.
    """
    return isinstance(x, AutoDiffXd)


def value_of(x: Any) -> float:
    """The float value of a double or AutoDiffXd scalar.

    Parameters
    ----------
    x : float or AutoDiffXd
        A scalar (a numpy scalar or int too).

    Returns
    -------
    float
        Its value (the derivatives dropped).
    """
    return x.value() if isinstance(x, AutoDiffXd) else float(x)


def quantize(x: Any, step: float) -> Any:
    """Round ``x`` to a multiple of ``step`` (no rounding for step <= 0).

    For AutoDiffXd the rounding error is added as a constant, so the derivative is one: the
    small-signal model of a quantizer is a unit gain plus quantization noise.

    Parameters
    ----------
    x : float or AutoDiffXd
        The value, in the unit of ``step``.
    step : float
        The quantum (the same unit); no rounding for ``step <= 0``.

    Returns
    -------
    float or AutoDiffXd
        ``x + (step floor(x / step + 0.5) - x)``, ``x``'s type.
    """
    if step <= 0.0:
        return x
    v = value_of(x)
    return x + (step * math.floor(v / step + 0.5) - v)


def _value(x: Any) -> Any:
    """``x``, or what it returns when it is a function (a branch evaluated only when taken)."""
    return x() if callable(x) else x


class ScalarMath:
    """The operations a component's equations use, for one kind of scalar.

    ``sin``, ``cos``, ``exp``, ``sqrt`` of the scalar; ``minimum(a, b)``; ``where(condition,
    then, otherwise)``: ``then`` where ``condition`` holds (a comparison of scalars: a bool
    for numbers, a ``Formula`` for expressions), each branch a value or a function of no
    arguments evaluated only if taken (a symbolic ``where`` takes both); ``quantize(x, step)``
    rounds to a multiple of ``step`` (none for ``step <= 0``). ``differentiates``: the scalar
    carries derivatives (an equation may give its small-signal slope there); ``symbolic``: it
    is a Drake ``Expression``.
    """

    def __init__(
        self,
        name: str,
        functions: tuple[Callable, Callable, Callable, Callable],
        minimum: Callable[[Any, Any], Any],
        where: Callable[[Any, Any, Any], Any],
        quantize: Callable[[Any, float], Any],
        differentiates: bool = False,
        symbolic: bool = False,
    ):
        self.name = name
        self.sin, self.cos, self.exp, self.sqrt = functions
        self.minimum = minimum
        self.where = where
        self.quantize = quantize
        self.differentiates = differentiates
        self.symbolic = symbolic

    def __repr__(self) -> str:
        return f"ScalarMath({self.name})"


def _where_number(condition: Any, then: Any, otherwise: Any) -> Any:
    return _value(then) if condition else _value(otherwise)


def _expression(x: Any) -> sym.Expression:
    return x if isinstance(x, sym.Expression) else sym.Expression(x)


def _where_symbolic(condition: Any, then: Any, otherwise: Any) -> Any:
    return sym.if_then_else(condition, _expression(_value(then)), _expression(_value(otherwise)))


def _floor_quantize(x: Any, step: float, floor: Callable[[Any], Any]) -> Any:
    return step * floor(x / step + 0.5) if step > 0.0 else x


def _minimum_by_value(a: Any, b: Any) -> Any:
    return a if value_of(a) <= value_of(b) else b


#: Python floats: the reference systems' simulation.
FLOAT = ScalarMath(
    "float",
    (math.sin, math.cos, math.exp, math.sqrt),
    min,
    _where_number,
    lambda x, step: _floor_quantize(x, step, math.floor),
)
#: AutoDiffXd: linearization. Branches on the value; a quantizer of unit slope.
AUTODIFF = ScalarMath(
    "AutoDiffXd", (np.sin, np.cos, np.exp, np.sqrt), _minimum_by_value, _where_number, quantize, differentiates=True
)
#: Drake symbolic ``Expression``: the fast forms (``SymbolicVectorSystem``).
SYMBOLIC = ScalarMath(
    "Expression",
    (sym.sin, sym.cos, sym.exp, sym.sqrt),
    sym.min,
    _where_symbolic,
    lambda x, step: _floor_quantize(x, step, sym.floor),
    symbolic=True,
)


def math_for(x: Any) -> ScalarMath:
    """The operations for scalars like ``x``: :data:`SYMBOLIC` for a Drake ``Expression`` or
    ``Variable``, :data:`AUTODIFF` for an AutoDiffXd, :data:`FLOAT` otherwise.

    Parameters
    ----------
    x : Any
        A scalar of the equations (float, AutoDiffXd, Expression or Variable).

    Returns
    -------
    ScalarMath
        The operations of its kind.
    """
    if isinstance(x, (sym.Expression, sym.Variable)):
        return SYMBOLIC
    if isinstance(x, AutoDiffXd):
        return AUTODIFF
    return FLOAT


#: Scalar types of the ttdesign systems: double for simulation, AutoDiffXd for linearization.
#: (Not symbolic Expression: the systems branch on values, so Drake's symbolic sparsity
#: analysis would fail; with this list Drake assumes direct feedthrough where declared. The
#: fast forms evaluate the same equations on expressions, :data:`SYMBOLIC`.)
SCALARS = [float, AutoDiffXd]
