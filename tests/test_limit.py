"""The limit of any LTI loop (:mod:`ttdesign.analysis.limit`): a closed form it must equal, a
brute-force controller that approaches it from above, the lower bound it must be for the
design's own loop, and the ``ttdesign limit`` command line."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from ttdesign.analysis.limit import (
    VERDICTS,
    LimitPlant,
    harmonic_floor,
    interval_limit,
    limit_plant,
    limit_study,
    predictor,
)
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.cli import main
from ttdesign.design import units


def random_walk(q: float, r: float, computation_delay: bool = True) -> LimitPlant:
    """``e+ = e + u + w`` (``w`` of variance q), ``y = e + v`` (``v`` of variance r)."""
    return LimitPlant(
        np.eye(1),
        np.array([1.0]),
        np.array([[math.sqrt(q), 0.0]]),
        np.array([1.0]),
        np.array([1.0]),
        np.array([0.0, math.sqrt(r)]),
        1e-3,
        computation_delay=computation_delay,
    )


def closed_form(q: float, r: float, steps: int, lead: int) -> float:
    """The infimum of ``E|e_k - e_(k-N)|^2`` for :func:`random_walk` (a scalar Riccati and the
    Rauch-Tung-Striebel smoother; no matrix of the module is used).

    The command is known to the controller, so the angle is ``e = e0 + m`` with ``e0`` the
    uncontrolled random walk and ``m`` whatever the controller makes of the measurements up to
    ``T = k - 1 - lead`` (``lead`` = 1 with the servo's one-period delay: ``u_k`` from ``y`` up
    to ``k - 1`` moves ``e_(k+1)``). The best it can do with ``D = e0_k - e0_(k-N)`` is to take
    away ``E[D | y up to T]`` (a repetitive loop of period N approaches it), leaving
    ``V = E|D - E[D | y_..T]|^2``. Split ``D = (w_T + ... + w_(k-1)) + (e0_T - e0_t)`` with
    ``t = k - N``: the ``lead + 1`` newest torque noises are unseen (``(lead + 1) q``), and the
    rest is the filtered error at ``T`` less the smoothed error at ``t`` with lag
    ``L = N - 1 - lead``::

        V = (lead + 1) q + P_f + P_s(L) - 2 C^L P_f

    with the predictor variance ``P = (q + sqrt(q^2 + 4 q r)) / 2`` (``P^2 / (P + r) = q``), the
    filtered variance ``P_f = P - q``, the smoother gain ``C = P_f / P``, the smoothed variance
    ``P_s(0) = P_f``, ``P_s(l) = P_f + C^2 (P_s(l - 1) - P)`` and the covariance of the
    smoothed error at ``t`` with the filtered error at ``T``, ``C^L P_f`` (the smoothed error
    less ``C`` times the next one is orthogonal to everything later). ``N = lead + 1`` gives
    ``N q``: the controller knows nothing newer, and doing nothing gives that too.
    """
    p = (q + math.sqrt(q * q + 4.0 * q * r)) / 2.0
    pf = p - q
    gain = pf / p
    lag = steps - 1 - lead
    ps = pf
    for _ in range(lag):
        ps = pf + gain * gain * (ps - p)
    return (lead + 1) * q + pf + ps - 2.0 * gain**lag * pf


def fir_value(q: float, r: float, steps: float, taps: int, lead: int = 1) -> float:
    """The weighted statistic ``(1 - f) E|e_k - e_(k-k0)|^2 + f E|e_k - e_(k-k0-1)|^2`` of the
    best controller whose ``m`` is an FIR filter of ``taps`` taps (lags ``lead + 1 ..``) of the
    open-loop measurements, by least squares over the impulse responses from the torque noise
    (``(1 + kappa) * box_N``, ``box_N`` the N-step sum) and the sensor noise
    (``kappa * (1 - z^-N)``): an upper bound of the infimum that falls toward it as ``taps``
    grows."""
    k0 = math.floor(steps)
    f = steps - k0
    rows, rhs = [], []
    for n, weight in ((k0, 1.0 - f), (k0 + 1, f)):
        if weight == 0.0:
            continue
        length = lead + taps + n + 2
        box = np.zeros(length)
        box[1 : n + 1] = 1.0
        diff = np.zeros(length)
        diff[0], diff[n] = 1.0, -1.0
        from_w, from_v = np.zeros((length, taps)), np.zeros((length, taps))
        for j in range(taps):
            lag = lead + 1 + j
            from_w[lag:, j] = box[: length - lag]
            from_v[lag:, j] = diff[: length - lag]
        rows += [math.sqrt(weight * q) * from_w, math.sqrt(weight * r) * from_v]
        rhs += [-math.sqrt(weight * q) * box, np.zeros(length)]
    a, y = np.vstack(rows), np.concatenate(rhs)
    kappa, *_ = np.linalg.lstsq(a, y, rcond=None)
    return float(np.sum((a @ kappa - y) ** 2))


@pytest.mark.parametrize("q, r", [(1.0, 1.0), (1e-2, 1.0), (1.0, 1e-3)])
@pytest.mark.parametrize("steps", [2, 3, 7, 40, 1000])
@pytest.mark.parametrize("delay", [True, False])
def test_whole_interval_equals_the_closed_form(q, r, steps, delay):
    variance, exact, method = interval_limit(random_walk(q, r, delay), steps)
    assert exact and method == "whole number of periods"
    assert variance == pytest.approx(closed_form(q, r, steps, 1 if delay else 0), rel=1e-10)


@pytest.mark.parametrize("q, r", [(1.0, 1.0), (1e-2, 1.0)])
@pytest.mark.parametrize("steps", [3.3, 6.7, 12.5])
def test_fractional_infimum_is_approached_from_above_and_above_the_interpolation(q, r, steps):
    """The factored infimum against the brute-force FIR controller (approaching from above:
    non-increasing in its length, never below), and never below ``(1 - f) V(k0) + f V(k0+1)``
    (the minimum of a sum is at least the sum of the minima)."""
    plant = random_walk(q, r)
    variance, exact, method = interval_limit(plant, steps)
    bound, bound_exact, _ = interval_limit(plant, steps, exact_steps=0)
    assert exact and method == "fractional, weight factored" and not bound_exact
    k0, f = math.floor(steps), steps - math.floor(steps)
    interpolated = (1 - f) * closed_form(q, r, k0, 1) + f * closed_form(q, r, k0 + 1, 1)
    assert bound == pytest.approx(interpolated, rel=1e-10)
    assert bound < variance
    fir = [fir_value(q, r, steps, taps) for taps in (20, 100, 400)]
    assert all(a >= b * (1 - 1e-12) for a, b in itertools.pairwise(fir))
    assert min(fir) >= variance * (1 - 1e-12)
    assert fir[-1] == pytest.approx(variance, rel=1e-6)


def test_fractional_infimum_tends_to_the_whole_ones():
    """As f goes to 0 (1) the weight goes to that of k0 (k0 + 1) periods, and the infimum
    comes down to that of the whole interval, from above and as sqrt(f): near each k0-th root
    of unity the weight ``(1 - f) k0^2 d^2 + f c`` has its zeros ~sqrt(f) off the unit circle,
    and the repetitive loop's poles can come no closer (10x smaller f: ~3.2x smaller gap)."""
    plant = random_walk(1.0, 1.0)
    for whole, sign in ((9, 1.0), (10, -1.0)):
        target = closed_form(1.0, 1.0, whole, 1)
        gaps = []
        for f in (1e-2, 1e-3, 1e-4):
            value, exact, method = interval_limit(plant, whole + sign * f)
            assert exact and method == "fractional, weight factored"
            gaps.append(value / target - 1.0)
        assert all(g > 0.0 for g in gaps)
        assert [a / b for a, b in itertools.pairwise(gaps)] == pytest.approx([10**0.5] * 2, rel=0.1)


def test_predictor_solves_its_riccati_equation():
    """Drake's DARE refined by Hewer's iteration: the scalar predictor variance of the closed form."""
    pred = predictor(random_walk(1.0, 0.25))
    assert pred.covariance[0, 0] == pytest.approx((1.0 + math.sqrt(1.0 + 4 * 0.25)) / 2.0, rel=1e-12)
    assert pred.residual < 1e-12


@pytest.fixture(scope="module")
def study(design):
    analyzer = RateAnalyzer(design)
    return analyzer, limit_study(design, analyzer=analyzer)


def test_limit_is_never_above_the_design_loop(study, design):
    """A lower bound: the design's controller is one of the causal LTI controllers the limit
    ranges over (its torque has no direct term from the measured angle), and its value carries
    the harmonics and command noise besides."""
    _, axes = study
    assert [a.axis for a in axes] == [0, 1, 2]
    for ax in axes:
        assert len(ax.points) == len(sweep_rates(design))
        for point, tuned in zip(ax.points, ax.tuned_ppm, strict=True):
            assert tuned is not None
            assert 0.0 < point.ppm <= tuned
        assert ax.verdict in VERDICTS
        if ax.verdict == "loop problem":
            assert ax.worst_limit.ppm <= ax.goal_ppm < max(ax.tuned_ppm)


def test_design_fractional_points_are_above_their_interpolation(study, design):
    """On the design's plants too: the exact fractional infimum at least the interpolated bound."""
    analyzer, axes = study
    for ax in axes:
        for point in ax.points:
            if point.exact and point.method.startswith("fractional"):
                plant = limit_plant(analyzer, ax.axis, point.rate)
                bound, _, _ = interval_limit(plant, point.steps, exact_steps=0)
                assert bound <= point.variance * (1 + 1e-9)


def test_harmonic_floor_is_at_most_the_sensor_harmonic_followed(study, design):
    """At 0.0046 deg/s the inner axis's sensor harmonic A1 and the unbalance share the
    frequency (one cycle per revolution). Following the angle exactly (the loop value that
    cancels the unbalance) leaves A1 alone, ``(1 - cos theta0) |A1|^2``: the trade can only be
    lower (the open-loop angle response to the torque is ~1e14 times the sensor's here)."""
    analyzer, _ = study
    rate = 0.0046 * units.DEG
    a1 = next(s for s in analyzer.sources(2, rate) if s.name == "A1")
    floor = harmonic_floor(analyzer, 2, rate)
    assert 0.0 <= floor <= (1 - math.cos(design.rate_test.interval)) * a1.amplitude**2 * (1 + 1e-9)


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def _strict(text: str):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_cli_json_has_limit_and_tuned_per_point(capsys, tmp_path):
    """The limit, the limit with margins (the first basis level, for time) and the tuned loop at
    each point, in that order; the verdict as the limit with margins decides it."""
    argv = ["--axis", "inner", "--rates", "1,15.73", "--basis-level", "0", "--json", "--out", str(tmp_path / "o")]
    code, out, _ = run(capsys, "limit", *argv)
    assert code == 0
    data = _strict(out)
    inner = data["axes"]["inner"]
    assert list(data["axes"]) == ["inner"] and inner["verdict"] in VERDICTS
    assert [p["rate_dps"] for p in inner["points"]] == [1.0, 15.73]
    for p in inner["points"]:
        assert 0.0 < p["limit_ppm"] <= p["tuned_ppm"]
        assert p["limit_ppm"] <= p["limit_margins_ppm"] <= p["tuned_ppm"] * (1 + 1e-9)
        assert p["limit_margins_basis_size"] > 0 and p["limit_margins_basis_level"] == 0
        gains = p["limit_margins_plant_gains"]  # the torque the gimbal receives 20 % off, the loop not told
        assert [g["gain"] for g in gains] == [0.8, 1.2] and all(g["spectral_radius"] < 1.0 for g in gains)
    worst_tuned = max(p["tuned_ppm"] for p in inner["points"])
    worst_margins = max(p["limit_margins_ppm"] for p in inner["points"])
    goal = data["goal_ppm"]
    if worst_tuned <= goal or max(p["limit_ppm"] for p in inner["points"]) > goal:
        assert inner["verdict"] in ("meets", "hardware problem")
    elif worst_margins <= goal:
        assert inner["verdict"] == "loop problem"
    else:  # above the goal: proven only by a converged optimum (an upper bound proves nothing)
        above = [p for p in inner["points"] if p["limit_margins_ppm"] > goal]
        proven = any(p["limit_margins_converged"] and p["limit_margins_met"] for p in above)
        assert inner["verdict"] == ("hardware problem" if proven else "not established")
    assert inner["worst_limit_margins"]["limit_margins_ppm"] == max(p["limit_margins_ppm"] for p in inner["points"])
    assert data["loop"] == "the tuned loop"  # the design state's, as the report's limit section
    names = {p.name for p in (tmp_path / "o").iterdir()}
    assert {"limit.csv", "limit.md", "fig6_limit.png", "fig6_limit.svg"} <= names


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--axis", "sideways"], "--axis"),
        (["--rates", "1,abc"], "--rates: got 'abc'"),
        (["--basis-level", "3"], "--basis-level: got 3"),
        (["--rates", "1000"], "--rates: got 1000 deg/s"),
        (["--set", "rate_test.interval_deg=-1"], "rate_test.interval_deg"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(capsys, argv, match):
    code, out, err = run(capsys, "limit", *argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ttdesign: error:") and match in lines[0]
