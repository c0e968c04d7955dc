"""The Youla filter of an axis servo: what the best loop with margins adds to the servo's
torque command (:mod:`ttdesign.analysis.youla` designs it).

Software on the servo computer, linear at the servo period: from the measured angle ``y``
and the commanded angle ``r`` (rad) it computes ``v`` (N m), added to the servo's torque
command. Inside it holds a model of the designed-around loop's response to ``v`` (so that
what it filters is what the disturbances do), the filter ``Q`` of the measured tracking
error and ``G`` of the command's second difference (zero on a ramp). One band of the
commanded rate at a time: a rate test knows its command, and the Diagram is built with the
band of the axis's commanded rate (:class:`YoulaSchedule`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LinearSystem, Multiplexer

__all__ = ["OrthonormalBasis", "YoulaFilter", "YoulaFilterParams", "YoulaSchedule", "section_pairs", "sections_of"]


@dataclasses.dataclass(frozen=True)
class OrthonormalBasis:
    """Strictly proper functions of ``z`` orthonormal in H2, one cascade of sections: a real
    pole ``p`` gives ``sqrt(1 - p^2) / (z - p)``, a pole pair ``p, conj(p)`` (given as ``p``, Im
    p > 0) two functions of its two states made orthonormal, each times the all-pass factors
    of the sections before it (the Takenaka-Malmquist construction; ``p = 0`` is a delay)."""

    sections: tuple[float | complex, ...]

    @property
    def size(self) -> int:
        return sum(2 if isinstance(p, complex) else 1 for p in self.sections)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)``: the functions are ``C (zI - A)^-1 B`` (lower block triangular ``A``).

        Returns
        -------
        tuple[np.ndarray, np.ndarray, np.ndarray]
            A, B, C.
        """
        n = self.size
        a, b, c = np.zeros((n, n)), np.zeros(n), np.zeros((n, n))
        row, gain, at = np.zeros(n), 1.0, 0  # the cascade's signal so far: row . x + gain input
        for p in self.sections:
            if not isinstance(p, complex):
                a[at] += row
                a[at, at] += p
                b[at] = gain
                c[at, at] = math.sqrt(1.0 - p * p)
                row, gain = -p * row, -p * gain
                row[at] += 1.0 - p * p
                at += 1
                continue
            block, local, (c1, c2), m2 = _pair(p)
            a[at : at + 2] += np.outer([1.0, 0.0], row)
            a[at : at + 2, at : at + 2] += block
            b[at] = gain
            c[at : at + 2, at : at + 2] = local
            row, gain = m2 * row, m2 * gain
            row[at] += c1
            row[at + 1] += c2
            at += 2
        return a, b, c

    def response(self, z: np.ndarray) -> np.ndarray:
        """The functions at the points ``z`` (unit circle): shape ``(len(z), size)``, from the
        sections' closed forms (no linear solve).

        Parameters
        ----------
        z : np.ndarray
            Points of the unit circle.

        Returns
        -------
        np.ndarray
            The functions' values, ``(len(z), size)``.
        """
        z = np.asarray(z, dtype=complex)
        out = np.zeros((z.size, self.size), dtype=complex)
        allpass = np.ones(z.size, dtype=complex)
        at = 0
        for p in self.sections:
            if not isinstance(p, complex):
                out[:, at] = allpass * math.sqrt(1.0 - p * p) / (z - p)
                allpass = allpass * (1.0 - p * z) / (z - p)
                at += 1
                continue
            block, local, (c1, c2), m2 = _pair(p)
            al, be = block[0, 0], block[1, 0]
            den = (z - al) ** 2 + be * be
            states = np.stack([(z - al) / den, be / den])  # (zI - A)^-1 [1, 0]
            out[:, at : at + 2] = allpass[:, None] * (local @ states).T
            allpass = allpass * (m2 + c1 * states[0] + c2 * states[1])
            at += 2
        return out


@functools.lru_cache(maxsize=4096)
def _pair(p: complex):
    """One resonant section in rotation form (``A = [[a, -b], [b, a]]``, input on the first
    state): the block, the map of its states to two orthonormal functions (the inverse of the
    Cholesky factor of their Gramian), the all-pass ``(1 - conj(p) z)(1 - p z) / ((z - p)(z -
    conj(p)))``'s output row ``(c1, c2)`` and its direct term ``|p|^2``. The Gramian in closed
    form: ``sum_k |p|^2k (cos^2, cos sin; cos sin, sin^2)(k theta)`` from ``1 / (1 - |p|^2)``
    and ``1 / (1 - p^2)``, with ``1 - |p|^2`` taken from ``log |p|`` (no cancellation near
    the unit circle)."""
    al, be = p.real, p.imag
    m2 = al * al + be * be
    block = np.array([[al, -be], [be, al]])
    inside = -math.expm1(2.0 * math.log(abs(p)))  # 1 - |p|^2
    theta = math.atan2(be, al)
    rotated = 1.0 / (inside + m2 * (2.0 * math.sin(theta) ** 2 - 1j * math.sin(2.0 * theta)))
    total = 1.0 / inside
    gram = 0.5 * np.array([[total + rotated.real, rotated.imag], [rotated.imag, total - rotated.real]])
    local = np.linalg.inv(np.linalg.cholesky(gram))
    c1 = -2.0 * al * (1.0 - m2)
    c2 = (1.0 - m2) * ((1.0 + m2) - 2.0 * al * al) / be
    return block, local, (c1, c2), m2


def sections_of(values: Sequence[float]) -> tuple[float | complex, ...]:
    """Sections from ``(re, im)`` pairs: a real pole where ``im`` is 0, else a pair.

    Parameters
    ----------
    values : sequence of float
        The poles' real and imaginary parts, flat (the design file's form).

    Returns
    -------
    tuple of float or complex
        One section per pair: a real pole, or the pole of a pair with its conjugate.
    """
    pairs = np.reshape(np.asarray(values, dtype=float), (-1, 2))
    return tuple(float(re) if im == 0.0 else complex(re, im) for re, im in pairs)


def section_pairs(sections: Sequence[float | complex]) -> list[float]:
    """The ``(re, im)`` pairs of sections, flat (the design file's form).

    Parameters
    ----------
    sections : sequence of float or complex
        Real poles and the poles of pairs.

    Returns
    -------
    list of float
        Real and imaginary part of each section in turn (0 for a real pole).
    """
    return [v for p in sections for v in (complex(p).real, complex(p).imag)]


@dataclasses.dataclass(frozen=True)
class YoulaFilterParams:
    """One band's filter (SI), in the parts it is made of: the model of the designed-around
    loop's response from ``v`` (N m) to the measured tracking error (rad): ``model_a``,
    ``model_b`` (rad per N m), ``model_c`` (state in rad); ``Q``: the sections of its
    :class:`OrthonormalBasis` and the weight of each function (N m/rad); ``G`` (of the
    command's second difference): the same (empty: none). As the Diagram runs it::

        e = (y - r) - model_c . m,        m+ = model_a m + model_b v
        q+ = A_Q q + B_Q e,               g+ = A_G g + B_G d2r,  d2r = r - 2 r(-1) + r(-2)
        v = w_Q' C_Q q + w_G' C_G g       (no direct term: the one-period computation delay)
    """

    period: float
    model_a: tuple[tuple[float, ...], ...]
    model_b: tuple[float, ...]
    model_c: tuple[float, ...]
    q_sections: tuple[float | complex, ...]
    q_weights: tuple[float, ...]
    g_sections: tuple[float | complex, ...] = ()
    g_weights: tuple[float, ...] = ()

    @classmethod
    def of(cls, period: float, model, q_sections, q_weights, g_sections=(), g_weights=()) -> YoulaFilterParams:
        """From arrays: ``model = (a, b, c)`` (n, n), (n,), (n,) and the bases' sections and weights.

        Parameters
        ----------
        period : float
            Servo period (s).
        model : tuple
            The loop's model ``(a, b, c)``: (n, n), (n,), (n,).
        q_sections : sequence
            Q's basis, by its sections (poles).
        q_weights : sequence of float
            Q's weights.
        g_sections : sequence
            G's basis (the command's filter), by its sections.
        g_weights : sequence of float
            G's weights.

        Returns
        -------
        YoulaFilterParams
            The filter.
        """
        a, b, c = (np.asarray(m, dtype=float) for m in model)
        return cls(
            float(period),
            tuple(tuple(float(v) for v in row) for row in a),
            tuple(float(v) for v in np.ravel(b)),
            tuple(float(v) for v in np.ravel(c)),
            tuple(q_sections),
            tuple(float(v) for v in q_weights),
            tuple(g_sections),
            tuple(float(v) for v in g_weights),
        )

    @property
    def size(self) -> int:
        """Number of states: the model's, each basis's, and two delays of ``r`` with ``G``."""
        g = OrthonormalBasis(self.g_sections).size
        return len(self.model_c) + OrthonormalBasis(self.q_sections).size + (g + 2 if g else 0)

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C)`` of the whole filter: states ``[m, q, r(-1), r(-2), g]``, inputs
        ``[measured_angle, commanded_angle]``, output the torque (N m).

        Returns
        -------
        tuple[np.ndarray, np.ndarray, np.ndarray]
            A, B, C (SI).
        """
        return _filter_matrices(self)

    def steady_state(self, angle: float, rate: float) -> np.ndarray:
        """The state on a steady ramp at ``angle`` (rad) now, ``rate`` (rad/s), with the
        measured angle on it: every state zero but the command's two delays (the last two
        periods' commanded angles), so that its second difference is zero from the start.

        Parameters
        ----------
        angle : float
            The commanded angle now (rad).
        rate : float
            The commanded rate (rad/s).

        Returns
        -------
        np.ndarray
            The filter's state.
        """
        x = np.zeros(self.size)
        if self.g_sections:
            at = len(self.model_c) + OrthonormalBasis(self.q_sections).size
            x[at], x[at + 1] = angle - rate * self.period, angle - 2.0 * rate * self.period
        return x


@functools.lru_cache(maxsize=256)
def _filter_matrices(params: YoulaFilterParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    am = np.array(params.model_a).reshape(len(params.model_c), len(params.model_c))
    bm, cm = np.array(params.model_b), np.array(params.model_c)
    aq, bq, cq = OrthonormalBasis(params.q_sections).matrices()
    n, mq = am.shape[0], aq.shape[0]
    g = OrthonormalBasis(params.g_sections)
    mg = g.size
    size = n + mq + (2 + mg if mg else 0)
    a, b, out = np.zeros((size, size)), np.zeros((size, 2)), np.zeros(size)
    out[n : n + mq] = np.array(params.q_weights) @ cq
    a[n : n + mq, n : n + mq] = aq
    a[n : n + mq, :n] = -np.outer(bq, cm)
    b[n : n + mq] = np.column_stack([bq, -bq])
    if mg:
        ag, bg, cg = g.matrices()
        d = n + mq
        a[d + 1, d] = 1.0  # r(-2) <- r(-1) <- r
        b[d, 1] = 1.0
        a[d + 2 :, d + 2 :] = ag
        a[d + 2 :, d] += -2.0 * bg
        a[d + 2 :, d + 1] += bg
        b[d + 2 :, 1] = bg
        out[d + 2 :] = np.array(params.g_weights) @ cg
    a[:n, :n] = am
    a[:n] += np.outer(bm, out)
    for m in (a, b, out):
        m.setflags(write=False)
    return a, b, out[None, :]


@dataclasses.dataclass(frozen=True)
class YoulaSchedule:
    """An axis's filters by band of the commanded rate: band k holds the rates (absolute,
    rad/s) from ``edges[k-1]`` to ``edges[k]`` (the first from 0, the last without end)."""

    edges: tuple[float, ...]
    filters: tuple[YoulaFilterParams, ...]

    def __post_init__(self) -> None:
        if len(self.filters) != len(self.edges) + 1:
            raise ValueError(
                f"{len(self.filters)} filters for {len(self.edges)} band edges: one more filter than edges"
            )
        if len({f.period for f in self.filters}) != 1:
            raise ValueError("the bands' filters have different servo periods: one servo computer runs them all")

    @property
    def period(self) -> float:
        """The servo period the filters were designed at (s)."""
        return self.filters[0].period

    def band(self, rate: float) -> int:
        """The band of ``rate`` (rad/s, either sign; 0 is in the first, though a held axis runs no
        filter: :meth:`flown`).

        Parameters
        ----------
        rate : float
            Commanded rate (rad/s).

        Returns
        -------
        int
            The band's index.
        """
        return int(np.searchsorted(np.array(self.edges), abs(rate), side="right"))

    def at(self, rate: float) -> YoulaFilterParams:
        """The filter of the band of ``rate`` (rad/s).

        Parameters
        ----------
        rate : float
            Commanded rate (rad/s).

        Returns
        -------
        YoulaFilterParams
            The band's filter.
        """
        return self.filters[self.band(rate)]

    def flown(self, rate: float) -> YoulaFilterParams | None:
        """The filter the servo computer runs at commanded rate ``rate`` (rad/s): its band's, or
        none for an axis held still (rate 0), which runs the cascade alone. A band's filter is
        designed around the loop turning in the band; at rest the joint friction linearizes to
        another plant, and the first band's filter there left the loop a marginal pair of modes
        (``|lambda| = 1 + 7e-8`` on the default design, inner axis).

        Parameters
        ----------
        rate : float
            Commanded rate (rad/s).

        Returns
        -------
        YoulaFilterParams | None
            The filter, or None at rest.
        """
        return None if rate == 0.0 else self.at(rate)


class YoulaFilter(Diagram):
    """The filter of one band as a Drake system (a discrete ``LinearSystem``: no Python runs
    per step). Inputs ``measured_angle`` and ``commanded_angle`` (rad); output
    ``youla_torque`` (N m), added to the servo's torque command."""

    def __init__(self, params: YoulaFilterParams):
        super().__init__()
        self.params = params
        a, b, c = params.matrices()
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem("y, r", Multiplexer(2))
        self._filter = builder.AddNamedSystem(
            "Q, G and the loop's model", LinearSystem(a, b, c, np.zeros((1, 2)), params.period)
        )
        builder.Connect(inputs.get_output_port(), self._filter.get_input_port())
        builder.ExportInput(inputs.get_input_port(0), "measured_angle")
        builder.ExportInput(inputs.get_input_port(1), "commanded_angle")
        builder.ExportOutput(self._filter.get_output_port(), "youla_torque")
        builder.BuildInto(self)

    def set_steady(self, context, angle: float, rate: float) -> None:
        """Put the filter on a steady ramp (:meth:`YoulaFilterParams.steady_state`) in the root
        ``context``.

        Parameters
        ----------
        context : Context
            The root context.
        angle : float
            The commanded angle now (rad).
        rate : float
            The commanded rate (rad/s).
        """
        state = self._filter.GetMyMutableContextFromRoot(context).get_mutable_discrete_state(0)
        state.SetFromVector(self.params.steady_state(angle, rate))
