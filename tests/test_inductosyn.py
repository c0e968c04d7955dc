"""Inductosyn (Eq. 10): the error equals Eq. 10, calibration leaves the residual, Eq. 9 mapping."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.design import DesignError, load_design, units, with_overrides
from ttdesign.models.params import table_model
from ttdesign.models.systems.inductosyn import (
    N_COEFFICIENTS,
    Inductosyn,
    InductosynParams,
    eq9_coefficients,
    eq10_basis,
    eq10_error,
)
from ttdesign.models.variants.inductosyn import inductosyn_params

A = units.ARCSEC


def measured(system, theta, noise=0.0):
    context = system.CreateDefaultContext()
    system.GetInputPort("true_angle").FixValue(context, [theta])
    system.GetInputPort("sensor_noise").FixValue(context, [noise])
    return system.GetOutputPort("measured_angle").Eval(context)[0]


def eq10_by_hand(theta, c, n):
    """Eq. 10 written term by term: sum_k A_k sin k + B_k cos k + sum_m C_m sin nm + D_m cos nm."""
    total = 0.0
    for k in range(1, 17):
        total += c[k - 1] * math.sin(k * theta) + c[16 + k - 1] * math.cos(k * theta)
    for m in range(1, 5):
        total += c[32 + m - 1] * math.sin(n * m * theta) + c[36 + m - 1] * math.cos(n * m * theta)
    return total


def test_error_equals_eq10_for_given_coefficients():
    rng = np.random.default_rng(4)
    c = rng.normal(0, 0.3, N_COEFFICIENTS) * A
    params = InductosynParams(360, tuple(c), None, 0.0, 0.0)
    system = Inductosyn(params)
    for theta in (0.0, 0.3, 1.7, -2.9, 123.456):
        expected = eq10_by_hand(theta, c, 360)
        assert eq10_error(theta, c, 360) == pytest.approx(expected, rel=1e-10, abs=1e-18)
        assert measured(system, theta) - theta == pytest.approx(expected, rel=1e-7, abs=1e-15)
    basis = eq10_basis(np.array([0.1, 0.2]), 360)
    assert basis.shape == (2, 40)
    assert basis @ c == pytest.approx([eq10_by_hand(0.1, c, 360), eq10_by_hand(0.2, c, 360)], rel=1e-10)


def test_calibration_is_subtracted():
    rng = np.random.default_rng(1)
    raw = rng.normal(0, 0.5, N_COEFFICIENTS) * A
    drift = rng.normal(0, 0.001, N_COEFFICIENTS) * A
    params = InductosynParams(360, tuple(raw), tuple(raw - drift), 0.0, 0.0)
    assert params.residual() == pytest.approx(drift, rel=1e-9, abs=1e-20)
    system = Inductosyn(params)
    assert measured(system, 0.77) - 0.77 == pytest.approx(eq10_by_hand(0.77, drift, 360), rel=1e-6, abs=1e-17)


def test_eq9_is_a_special_case_of_eq10(design):
    """Eq. 9's harmonics (A0 at 2, A1 at 1, A2 at 16, C1-C3 at n, 2n, 4n) written as Eq. 10."""
    b = design.rate_budget
    psi2, psi3 = 0.4, 2.1
    c = eq9_coefficients({k: getattr(b, k) for k in ("A0", "A1", "A2", "C1", "C2", "C3")}, psi2, psi3)
    for theta in (0.2, 1.1, 3.0):
        eq9 = (
            b.A0 * math.sin(2 * theta + psi2)
            + b.A1 * math.sin(theta + psi3)
            + b.A2 * math.sin(16 * theta + psi3)
            + b.C1 * math.sin(360 * theta + psi2)
            + b.C2 * math.sin(720 * theta + psi2)
            + b.C3 * math.sin(1440 * theta + psi2)
        )
        assert eq10_error(theta, c, 360) == pytest.approx(eq9, rel=1e-9)


def test_from_design_raw_and_calibrated(design):
    rng = np.random.default_rng(0)
    params = inductosyn_params(design, rng)
    raw = np.array(params.coefficients)
    amps = np.hypot(raw[[0, 15]], raw[[16, 31]])
    assert amps / A == pytest.approx([0.25, 0.25])  # k = 1 and 16, the dominant low harmonics
    residual_amps = np.hypot(params.residual()[:16], params.residual()[16:32])
    assert residual_amps.max() / A == pytest.approx(
        design.sensor.variants["inductosyn"].long_term_stability / A, rel=1e-9
    )
    assert params.noise_rms == pytest.approx(math.hypot(0.01, 0.0003) * A)


def test_output_resolution():
    params = InductosynParams(360, (0.0,) * 40, None, 0.0, 0.04 * A)
    value = measured(Inductosyn(params), 1.234567)
    assert value / (0.04 * A) == pytest.approx(round(value / (0.04 * A)), abs=1e-6)
    assert abs(value - 1.234567) <= 0.02 * A + 1e-15


def test_ports_and_autodiff():
    rng = np.random.default_rng(3)
    c = rng.normal(0, 1, 40) * A
    system = Inductosyn(InductosynParams(360, tuple(c), None, 0.0, 0.0))
    assert [system.get_input_port(i).get_name() for i in range(2)] == ["true_angle", "sensor_noise"]
    assert system.GetOutputPort("measured_angle").size() == 1
    ad = system.ToAutoDiffXd()
    context = ad.CreateDefaultContext()
    theta = 0.9
    ad.GetInputPort("true_angle").FixValue(context, [AutoDiffXd(theta, [1.0, 0.0])])
    ad.GetInputPort("sensor_noise").FixValue(context, [AutoDiffXd(0.0, [0.0, 1.0])])
    d = ad.GetOutputPort("measured_angle").Eval(context)[0].derivatives()
    h = 1e-6
    slope = (eq10_by_hand(theta + h, c, 360) - eq10_by_hand(theta - h, c, 360)) / (2 * h)
    assert d[0] == pytest.approx(1 + slope, rel=1e-6)
    assert d[1] == 1.0


# -- the calibration run of the design (sensor.inductosyn.calibration_points) ----------------------

#: One calibration point's error: the divided circle's 0.008 arcsec rms and the Inductosyn's
#: drive (0.01) and thermal (0.0003) noise averaged over 16 readings (paper, Table 7 text).
POINT_NOISE = math.hypot(0.008, math.hypot(0.01, 0.0003) / 4) * A


def _mean_square(c: np.ndarray) -> float:
    """Mean square over the circle of an Eq. 10 error: half the sum of the squared coefficients."""
    return float(np.sum(np.asarray(c) ** 2) / 2)


@pytest.mark.parametrize("points", [2881, 16384, 262144])
def test_calibration_points_leave_the_least_squares_floor(points):
    """With no drift, what N points leave is the fit's error alone: rms over the circle
    sigma sqrt(40 / N), checked against a dense grid of Eq. 10 (and its mean square in closed
    form); it is a fixed pattern scaled by 1/sqrt(N) (its phases do not depend on N)."""
    design = load_design(
        overrides=["sensor.inductosyn.long_term_stability_arcsec=0", f"sensor.inductosyn.calibration_points={points}"]
    )
    residual = inductosyn_params(design, np.random.default_rng(0)).residual()
    floor = POINT_NOISE * math.sqrt(40 / points)
    assert math.sqrt(_mean_square(residual)) == pytest.approx(floor, rel=1e-12)
    grid = np.linspace(0.0, 2 * math.pi, 8 * 1440, endpoint=False)
    assert np.sqrt(np.mean(eq10_error(grid, residual, 360) ** 2)) == pytest.approx(floor, rel=1e-9)
    reference = load_design(
        overrides=["sensor.inductosyn.long_term_stability_arcsec=0", "sensor.inductosyn.calibration_points=4000"]
    )
    pattern = inductosyn_params(reference, np.random.default_rng(0)).residual()
    # residual = raw - (raw - fit): the subtraction's roundoff is that of the raw 1 arcsec error
    np.testing.assert_allclose(residual, pattern * math.sqrt(4000 / points), rtol=1e-12, atol=1e-15 * A)


def test_more_points_leave_less_and_nothing_else_moves(design):
    """The fit error adds to the drift: the mean square over the circle falls with N towards
    the drift's alone (N = 0, the default, an exact fit); the fit error's phases come from a
    generator of their own, so the other components' random phases stay as they were."""
    drift = _mean_square(inductosyn_params(design, np.random.default_rng(1)).residual())
    base = table_model(design)
    previous = math.inf
    for points in (2881, 16384, 262144, 10**7):
        variant = with_overrides(design, [f"sensor.inductosyn.calibration_points={points}"])
        params = inductosyn_params(variant, np.random.default_rng(1))
        total = _mean_square(params.residual())
        fit = (POINT_NOISE * math.sqrt(40 / points)) ** 2
        # drift and fit have independent random phases: the sum is within their cross term
        assert abs(total - drift - fit) <= 2 * math.sqrt(drift * fit) + 1e-30
        assert total < previous or points == 2881
        previous = total
        model = table_model(variant)
        for old, new in zip(base.axes, model.axes, strict=True):
            assert (new.drive, new.bearing) == (old.drive, old.bearing)
            assert new.sensor.coefficients == old.sensor.coefficients
    with pytest.raises(DesignError, match=r"calibration_points: got 2000 with sensor.inductosyn.speed = 360"):
        load_design(overrides=["sensor.inductosyn.calibration_points=2000"])


def test_the_closed_form_reads_the_calibrated_residual(design):
    """Components view: the sensor's harmonic sources are the residual's harmonics, fit error
    included, so their mean square is the residual's."""
    variant = with_overrides(
        design, ["simulation.disturbances=components", "sensor.inductosyn.calibration_points=2881"]
    )
    model = table_model(variant)
    records = [d for d in model.axes[2].sensor.disturbances() if d.kind == "harmonic"]
    assert len(records) == 20
    total = sum(d.amplitude**2 / 2 for d in records)
    assert total == pytest.approx(_mean_square(model.axes[2].sensor.residual()), rel=1e-12)
    sources = RateAnalyzer(variant, model).sources(2, 10 * units.DEG)
    sensor = {s.phasor for s in sources if s.kind == "harmonic" and s.input == "inner_sensor_noise"}
    assert sensor == {d.phasor for d in records}
