"""Stability margins of an axis's loop broken at the drive's torque command: the classical
gain and phase margins and the continuous slacks the tuner constrains (Table 10's loops, Fig. 4).

The loop gain comes from the closed loop itself (:func:`open_loop`: ``L = -T / (1 + T)`` from the
injection at the drive to the torque command), so no loop is cut open in the Diagram. Used by
the tuner, the limit with margins and the report; frequencies in rad/s unless named ``_hz``.
The bearing's natural frequency the loop must stay below (:func:`bearing_frequency`) is here
too, for the tuner and the limit with margins alike.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy import optimize

from ttdesign.analysis.linearize import LinearModel
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.design import Design
from ttdesign.models.diagram import AXIS_NAMES
from ttdesign.models.params import supported_masses
from ttdesign.models.variants import bearing_kind

__all__ = [
    "GM_BAND_DEG",
    "GRID_POINTS",
    "PM_BAND_DB",
    "Margins",
    "bearing_frequency",
    "gain_margins",
    "loop_margins",
    "loop_model",
    "loop_slacks",
    "open_loop",
]

#: Number of frequencies of the margin search grid, log spaced up to Nyquist.
GRID_POINTS = 240


def loop_model(analyzer: RateAnalyzer, axis: int, rate: float) -> LinearModel:
    """The closed loop of ``analyzer``'s design from the injection at ``axis``'s drive input to
    the servo's torque command, with ``axis`` turning at ``rate`` (rad/s).

    Parameters
    ----------
    analyzer : RateAnalyzer
        The design's rate analyzer.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    rate : float
        Rate (rad/s).

    Returns
    -------
    LinearModel
        The SISO closed loop.
    """
    n = AXIS_NAMES[axis]
    return analyzer.linear_model(axis, rate).select([f"{n}_torque_injection"], [f"{n}_torque_command"])


def open_loop(model: LinearModel, omega: float | np.ndarray) -> np.ndarray:
    """The loop gain ``L`` at ``omega`` (rad/s) from the closed loop ``T`` of :func:`loop_model`.

    With the injection ``d`` added to the command ``c`` (``u = c + d``) and ``c = -L u``,
    ``T = c / d = -L / (1 + L)``, so ``L = -T / (1 + T)``: exact, with no loop cut open in the
    Diagram (and so no need for the open loop to be stable).

    Parameters
    ----------
    model : LinearModel
        The injection-to-command loop (:func:`loop_model`).
    omega : float | np.ndarray
        Angular frequencies (rad/s).

    Returns
    -------
    np.ndarray
        L at each frequency.
    """
    t = model.siso_response(omega)
    return -t / (1.0 + t)


@dataclasses.dataclass(frozen=True)
class Margins:
    """Classical margins of the loop broken at the drive's torque command.

    ``upper``/``lower_gain_margin_db``: how far the loop gain may rise or fall before a closed
    loop pole reaches the unit circle (``L = -1/k`` at a phase crossover); ``inf`` when no
    crossover bounds that direction. ``phase_margin_deg``: the least ``180 - |arg L|`` over the
    gain crossovers; ``crossover_hz``: the highest gain crossover."""

    rate: float  #: operating point, rad/s
    upper_gain_margin_db: float
    lower_gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    gain_crossovers_hz: tuple[float, ...]
    phase_crossovers_hz: tuple[float, ...]

    @property
    def gain_margin_db(self) -> float:
        return min(self.upper_gain_margin_db, self.lower_gain_margin_db)


def loop_margins(model: LinearModel, rate: float = 0.0, points: int = GRID_POINTS) -> Margins:
    """Margins of :func:`open_loop` from a log grid (1 mHz to Nyquist), each crossing refined
    by Brent's method on the exact frequency response (kept with ``model``: computed once).

    Parameters
    ----------
    model : LinearModel
        The injection-to-command loop (:func:`loop_model`).
    rate : float
        The operating point's rate (rad/s), kept in the result.
    points : int
        Points of the log grid.

    Returns
    -------
    Margins
        Gain and phase margins and crossover frequencies.
    """
    cached = model.__dict__.setdefault("_margins", {})
    if points not in cached:
        cached[points] = _margins(model, rate, points)
    return dataclasses.replace(cached[points], rate=rate)


def _margins(model: LinearModel, rate: float, points: int) -> Margins:
    nyquist = math.pi / model.period
    return gain_margins(lambda w: open_loop(model, w), nyquist, rate, np.geomspace(2 * math.pi * 1e-3, nyquist, points))


def gain_margins(
    loop_gain: Callable[[np.ndarray], np.ndarray], nyquist: float, rate: float, grid: np.ndarray
) -> Margins:
    """The classical margins of a loop given by its loop gain ``L(omega)`` (a function of an
    array of rad/s), the crossings found on ``grid`` (rad/s, increasing, up to ``nyquist``:
    it must resolve every crossing) and refined by Brent's method on ``loop_gain``.

    Parameters
    ----------
    loop_gain : Callable[[np.ndarray], np.ndarray]
        ``L(omega)`` at an array of angular frequencies (rad/s).
    nyquist : float
        The Nyquist frequency (rad/s).
    rate : float
        The operating point's rate (rad/s), recorded with the margins.
    grid : np.ndarray
        The search grid (rad/s, increasing).

    Returns
    -------
    Margins
        The gain and phase margins and their crossings.
    """
    omega = np.minimum(np.asarray(grid, dtype=float), nyquist * (1 - 1e-9))
    loop = loop_gain(omega)
    mag = np.abs(loop)

    def at(w: float) -> complex:
        return complex(loop_gain(np.array([w]))[0])

    def log_mag(w: float) -> float:
        return float(np.log(abs(at(w))))

    def imag(w: float) -> float:
        value = at(w)
        return float(value.imag / max(abs(value), 1e-300))

    gain_cross, phase_cross = [], []
    for k in range(omega.size - 1):
        if (mag[k] - 1.0) * (mag[k + 1] - 1.0) < 0:
            gain_cross.append(optimize.brentq(log_mag, omega[k], omega[k + 1], xtol=1e-12, rtol=1e-12))
        if loop[k].imag * loop[k + 1].imag < 0 and (loop[k].real < 0 or loop[k + 1].real < 0):
            w = optimize.brentq(imag, omega[k], omega[k + 1], xtol=1e-12, rtol=1e-12)
            if at(w).real < 0:
                phase_cross.append(w)
    # At Nyquist a real loop's L is real: a crossover there if it is negative.
    if at(nyquist).real < 0:
        phase_cross.append(nyquist)
    upper, lower = math.inf, math.inf
    for w in phase_cross:
        m = abs(at(w))
        db = 20 * math.log10(m)
        if m < 1:
            upper = min(upper, -db)
        else:
            lower = min(lower, db)
    pm = math.inf
    for w in gain_cross:
        pm = min(pm, 180.0 - abs(math.degrees(np.angle(at(w)))))
    return Margins(
        rate,
        upper,
        lower,
        pm,
        max(gain_cross) / (2 * math.pi) if gain_cross else 0.0,
        tuple(w / (2 * math.pi) for w in gain_cross),
        tuple(w / (2 * math.pi) for w in phase_cross),
    )


#: Widths of the bands that make the classical margins continuous (see :func:`loop_slacks`).
GM_BAND_DEG = 10.0
PM_BAND_DB = 1.0


def _least(f: Callable, grid: np.ndarray, extra: Sequence[float] = ()) -> tuple[float, float]:
    """The least of ``f`` over ``grid`` and ``extra`` frequencies, refined by a bounded search
    around the grid's least: ``(value, frequency)``."""
    values = f(grid)
    k = int(np.argmin(values))
    best, where = float(values[k]), float(grid[k])
    if extra:
        extra = np.asarray(extra, dtype=float)
        more = f(extra)
        if float(more.min()) < best:
            best, where = float(more.min()), float(extra[int(np.argmin(more))])
    a, b = np.log(grid[max(k - 1, 0)]), np.log(grid[min(k + 1, grid.size - 1)])
    if b > a:
        found = optimize.minimize_scalar(
            lambda u: float(f(np.array([math.exp(u)]))[0]), bounds=(a, b), method="bounded", options={"xatol": 1e-10}
        )
        if float(found.fun) < best:
            best, where = float(found.fun), math.exp(float(found.x))
    return best, where


def _band_pieces(loop: np.ndarray, log_g: float, log_d: float, p: float, e: float):
    """The four pieces of the margin bands at loop gains ``loop`` (gain band: ``rho / log_g - 1``,
    ``theta / e - 1``; phase band: ``rho / log_d - 1``, ``theta / p - 1``, ``rho = |ln |L||``,
    ``theta = |arg(-L)|``) and their sensitivities ``kappa`` to ``d ln L`` (``d piece =
    Re(kappa dL / L)``)."""
    log_l = np.log(loop)
    rho, theta = np.abs(log_l.real), np.abs(np.angle(-loop))
    s_rho, s_theta = np.sign(log_l.real), np.sign(np.angle(-loop))
    pieces = np.stack([rho / log_g - 1.0, theta / e - 1.0, rho / log_d - 1.0, theta / p - 1.0])
    kappas = np.stack([s_rho / log_g + 0j, -1j * s_theta / e, s_rho / log_d + 0j, -1j * s_theta / p])
    return pieces, kappas


def _outside(pieces: np.ndarray) -> np.ndarray:
    """The distance out of both bands: the least of the two bands, each the larger piece."""
    return np.minimum(np.maximum(pieces[0], pieces[1]), np.maximum(pieces[2], pieces[3]))


def _margin_sensitivity(model: LinearModel, omega: float, bands) -> tuple:
    """How the margin slack moves at its least frequency ``omega``: ``("smooth", kappa)`` when
    one piece is active (the envelope theorem), or ``("kink", k1, k2, s1, s2)`` when the least
    sits where the band's two pieces cross (their slopes in frequency of opposite sign), so the
    crossing moves with the loop: ``d = (d1 s2 - d2 s1) / (s2 - s1)``."""
    loop = open_loop(model, np.array([omega]))
    pieces, kappas = _band_pieces(loop, *bands)
    pieces, kappas = pieces[:, 0], kappas[:, 0]
    band = (0, 1) if max(pieces[0], pieces[1]) <= max(pieces[2], pieces[3]) else (2, 3)
    i1, i2 = band if pieces[band[0]] >= pieces[band[1]] else band[::-1]
    # d ln L / d omega: dT/dz = -C (zI - A)^-2 B, dz/domega = j T_s z.
    z = np.exp(1j * omega * model.period)
    resolvent = z * np.eye(model.A.shape[0]) - model.A
    y = np.linalg.solve(resolvent, model.B[:, 0])
    xi = np.linalg.solve(resolvent.T, model.C[0])
    t = model.C[0] @ y + model.D[0, 0]
    dlog = (-(xi @ y) * 1j * model.period * z) / (t * (1.0 + t))
    s1, s2 = float(np.real(kappas[i1] * dlog)), float(np.real(kappas[i2] * dlog))
    if abs(pieces[i1] - pieces[i2]) <= 1e-5 and s1 * s2 < 0:
        return ("kink", complex(kappas[i1]), complex(kappas[i2]), s1, s2)
    return ("smooth", complex(kappas[i1]))


def _refine_kink(model: LinearModel, outside: Callable, margin: float, omega: float, bands) -> tuple[float, float]:
    """Where the least sits on a crossing of two pieces (a kink, :func:`_margin_sensitivity`),
    the crossing found to roundoff (Brent's method on the pieces' difference), so that the
    slack and its derivative are exact there, not to the frequency search's tolerance."""
    kind = _margin_sensitivity(model, omega, bands)
    if kind[0] != "kink":
        return margin, omega
    pieces = _band_pieces(open_loop(model, np.array([omega])), *bands)[0][:, 0]
    band = (0, 1) if max(pieces[0], pieces[1]) <= max(pieces[2], pieces[3]) else (2, 3)

    def gap(w: float) -> float:
        p = _band_pieces(open_loop(model, np.array([w])), *bands)[0][:, 0]
        return float(p[band[0]] - p[band[1]])

    lo, hi = omega * (1 - 1e-4), omega * (1 + 1e-4)
    if gap(lo) * gap(hi) >= 0:
        return margin, omega
    w = optimize.brentq(gap, lo, hi, xtol=1e-15 * omega, rtol=1e-15)
    value = float(outside(np.array([w]))[0])
    return (value, w) if value <= margin + 1e-9 else (margin, omega)


def loop_slacks(
    model: LinearModel,
    gain_margin_db: float,
    phase_margin_deg: float,
    max_crossover_hz: float,
    points: int = GRID_POINTS,
) -> tuple[float, float, tuple]:
    """Continuous forms of the loop constraints, for the solver. The classical margins jump
    when a crossover appears or vanishes (the solver then stalls), so the program asks instead
    that the Nyquist curve keep out of two thin bands around the points the margins test:

    - the gain band: within ``GM_BAND_DEG`` of -180 deg with the gain within the gain margin of
      1 (both directions), and the phase band: within ``PM_BAND_DB`` of unit gain with the phase
      within the phase margin of -180 deg. The margin slack is the least over frequency of the
      normalised distance out of the bands (>= 0: both classical margins hold, with those small
      allowances to spare);
    - bandwidth slack: ``-ln max |L|`` from ``max_crossover_hz`` to Nyquist (>= 0: no crossover
      above the limit).

    The least is taken over a log grid, the exact gain and phase crossings, and a bounded
    search around the grid's least. ``model``: the injection-to-command loop (:func:`loop_model`).
    Returns the two slacks and, for each, ``(frequency rad/s, kappa)`` with ``d slack = Re(kappa dL / L)``
    at that frequency (None where the slack does not move).

    Parameters
    ----------
    model : LinearModel
        The injection-to-command loop (:func:`loop_model`).
    gain_margin_db : float
        Gain margin (dB).
    phase_margin_deg : float
        Phase margin (deg).
    max_crossover_hz : float
        Largest crossover frequency (Hz).
    points : int
        Points of the log grid.

    Returns
    -------
    tuple[float, float, tuple]
        Margin slack, bandwidth slack, and each one's (frequency rad/s, kappa) or None.
    """
    nyquist = math.pi / model.period
    omega = np.geomspace(2 * math.pi * 1e-3, nyquist * (1 - 1e-9), points)
    log_g = math.log(10 ** (gain_margin_db / 20.0))
    log_d = math.log(10 ** (PM_BAND_DB / 20.0))
    p, e = math.radians(phase_margin_deg), math.radians(GM_BAND_DEG)

    bands = (log_g, log_d, p, e)

    def outside(w: np.ndarray) -> np.ndarray:
        return _outside(_band_pieces(open_loop(model, w), *bands)[0])

    m = loop_margins(model, points=points)
    crossings = [2 * math.pi * f for f in (*m.gain_crossovers_hz, *m.phase_crossovers_hz)]
    margin, w_margin = _least(outside, omega, crossings)
    margin, w_margin = _refine_kink(model, outside, margin, w_margin, bands)
    sensitivity = (w_margin, _margin_sensitivity(model, w_margin, bands))
    w_limit = 2 * math.pi * max_crossover_hz
    if w_limit >= nyquist:
        return margin, math.inf, (sensitivity, None)
    high = np.concatenate([[w_limit], omega[omega > w_limit]])
    peak, w_peak = _least(lambda w: -np.log(np.abs(open_loop(model, w))), high)
    return margin, peak, (sensitivity, (w_peak, ("smooth", -1.0 + 0j)))


def bearing_frequency(design: Design, axis: int) -> float:
    """The bearing's natural frequency (Hz) the loop must stay below: the magnetic bearing's
    suspension (Fig. 14, about 100 Hz), or the air bearing's radial stiffness on the mass it
    carries.

    Parameters
    ----------
    design : Design
        The design.
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).

    Returns
    -------
    float
        Natural frequency (Hz).
    """
    return bearing_kind(design).natural_frequency(design, supported_masses(design)[axis])
