"""Inductosyn (Eq. 10): the error equals Eq. 10, calibration leaves the residual, Eq. 9 mapping."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from ttdesign.design import units
from ttdesign.models.params import inductosyn_params
from ttdesign.models.systems.inductosyn import (
    N_COEFFICIENTS,
    Inductosyn,
    InductosynParams,
    eq9_coefficients,
    eq10_basis,
    eq10_error,
)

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
    assert residual_amps.max() / A == pytest.approx(design.sensor.inductosyn.long_term_stability / A, rel=1e-9)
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
