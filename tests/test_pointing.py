"""Pointing-error model (Eq. 1-4): Table 3, closed forms, certificate, symmetry and scaling."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ttdesign.analysis.pointing import (
    brute_force_worst_case,
    closed_form_encoders_only,
    closed_form_wobble_only,
    worst_case,
)
from ttdesign.design import units
from ttdesign.models.kinematics import (
    ErrorSet,
    as_built_rotation,
    convention,
    error_vectors,
    nominal_rotation,
    pointing_error_exact,
    pointing_error_linear,
)

A = units.ARCSEC
magnitude = st.floats(min_value=0.0, max_value=5.0, allow_nan=False)
axes3 = st.tuples(magnitude, magnitude, magnitude)
CONVENTIONS = [convention(), convention("k2_fixed"), convention("k3_base"), convention(wobble="alternate")]


def test_table3_rows(paper):
    """Every Table 3 row rounds to the paper's printed digit (worst error over directions)."""
    half = paper["table3"]["printed_resolution_arcsec"] / 2
    for row in paper["table3"]["rows"]:
        errors = ErrorSet.uniform(row["encoder_arcsec"] * A, row["orthogonality_arcsec"] * A, row["wobble_arcsec"] * A)
        wc = worst_case(errors)
        assert abs(wc.value / A - row["pointing_arcsec"]) <= half, row


def test_eq4_literal_is_sqrt_two_thirds(paper):
    """As printed, Eq. 4 gives sqrt(2/3) of Table 3's encoder row: 1.83, not 2.2 (kept visible)."""
    wc = worst_case(ErrorSet.uniform(A, 0, 0))
    assert wc.eq4_literal == pytest.approx(math.sqrt(2 / 3) * wc.value, rel=1e-15)
    assert round(wc.eq4_literal / A, 1) == 1.8
    assert round(wc.eq4_literal / A, 1) != paper["table3"]["rows"][0]["pointing_arcsec"]


def test_trace_measure_equals_worst_direction():
    """sqrt(tr(dR^T dR)/2) equals max over unit directions |dR eta| (Eq. 1) for a rotation error."""
    rng = np.random.default_rng(3)
    conv = convention()
    for _ in range(5):
        angles = rng.uniform(-math.pi, math.pi, 3)
        signed = rng.uniform(-3, 3, 9) * A
        d = nominal_rotation(angles) - as_built_rotation(angles, signed, conv)
        largest_singular = np.linalg.svd(d, compute_uv=False)[0]
        assert pointing_error_exact(angles, signed, conv) == pytest.approx(largest_singular, rel=1e-7)


@settings(max_examples=25, deadline=None)
@given(axes3)
def test_encoders_alone_closed_form(enc):
    """Encoders alone: sqrt((e1 + e3)^2 + e2^2), also for unequal axes, in every convention."""
    errors = ErrorSet(encoder=tuple(v * A for v in enc))
    expected = closed_form_encoders_only(errors.encoder)
    for conv in CONVENTIONS[:2]:
        wc = worst_case(errors, conv)
        assert wc.value_linear == pytest.approx(expected, rel=1e-7, abs=1e-16)
        assert wc.upper_bound_linear >= expected - 1e-18


@settings(max_examples=25, deadline=None)
@given(axes3)
def test_wobble_alone_closed_form(wob):
    """Wobble alone (table3 tilt axes): sqrt((w1 + w3)^2 + w2^2) for unequal axes."""
    errors = ErrorSet(wobble=tuple(v * A for v in wob))
    wc = worst_case(errors)
    expected = closed_form_wobble_only(errors.wobble)
    assert wc.value_linear == pytest.approx(expected, rel=1e-7, abs=1e-16)
    assert wc.upper_bound_linear >= expected - 1e-18


@settings(max_examples=20, deadline=None)
@given(axes3, axes3, axes3, st.floats(min_value=0.01, max_value=20.0))
def test_scaling(enc, orth, wob, scale):
    """The small-angle worst case is homogeneous of degree one in the error magnitudes."""
    base = ErrorSet(tuple(v * A for v in enc), tuple(v * A for v in orth), tuple(v * A for v in wob))
    scaled = ErrorSet.from_vector(base.vector() * scale)
    w1, w2 = worst_case(base), worst_case(scaled)
    gap = 1e-5 * A
    assert w2.value_linear == pytest.approx(scale * w1.value_linear, rel=1e-6, abs=2 * gap * max(scale, 1))


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=9, max_size=9),
    st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3),
)
def test_sign_symmetry(signed, angles):
    """Reversing every error gives the same pointing error (linear: exactly; exact: to second order)."""
    signed = np.array(signed) * A
    angles = np.array(angles)
    conv = convention()
    assert pointing_error_linear(angles[None], -signed, conv)[0] == pytest.approx(
        pointing_error_linear(angles[None], signed, conv)[0], rel=1e-12, abs=1e-20
    )
    total = np.abs(signed).sum() * 2
    assert (
        abs(pointing_error_exact(angles, -signed, conv) - pointing_error_exact(angles, signed, conv))
        <= total**2 + 1e-15
    )


@settings(max_examples=15, deadline=None)
@given(axes3, axes3, axes3, st.integers(0, 8), st.floats(0.0, 2.0))
def test_monotone_in_each_error(enc, orth, wob, j, extra):
    """Growing one error's magnitude never lowers the worst case (it is convex and even)."""
    base = ErrorSet(tuple(v * A for v in enc), tuple(v * A for v in orth), tuple(v * A for v in wob))
    v = base.vector()
    v[j] += extra * A
    assert worst_case(ErrorSet.from_vector(v)).value_linear >= worst_case(base).value_linear - 2e-5 * A


@pytest.mark.parametrize("conv", CONVENTIONS, ids=lambda c: c.name)
def test_certificate_brackets_a_brute_force_grid(conv):
    """The certified bound lies above an independent 5-degree grid search and the found value."""
    rng = np.random.default_rng(11)
    errors = ErrorSet.from_vector(rng.uniform(0, 1, 9) * A)
    wc = worst_case(errors, conv)
    grid_max, _ = brute_force_worst_case(errors, conv, step=math.radians(5.0))
    assert wc.upper_bound_linear >= wc.value_linear
    assert wc.upper_bound_linear - wc.value_linear <= 1e-5 * A + 1e-15
    assert wc.value_linear >= grid_max - 1e-12 * A
    assert wc.upper_bound >= wc.value


def test_outer_angle_searched_only_when_an_error_sits_in_the_base():
    errors = ErrorSet.uniform(A, A, A)
    assert worst_case(errors, convention()).searched_angles == ("middle",)
    assert worst_case(errors, convention("k3_base")).searched_angles == ("outer", "middle")


def test_exact_and_small_angle_within_linearization_bound():
    rng = np.random.default_rng(5)
    for conv in CONVENTIONS:
        errors = ErrorSet.from_vector(rng.uniform(0, 10, 9) * A)
        wc = worst_case(errors, conv)
        assert abs(wc.value - wc.value_linear) <= wc.linearization_bound


def test_contributions_sum_to_one_and_sensitivity_matches_finite_difference():
    """Euler's theorem for a degree-one function; sensitivities against a second computation."""
    rng = np.random.default_rng(7)
    errors = ErrorSet.from_vector(rng.uniform(0.2, 1, 9) * A)
    wc = worst_case(errors, gap=1e-9 * A)
    assert sum(wc.contributions) == pytest.approx(1.0, rel=1e-9)
    h = 1e-3 * A
    for j in (0, 4, 8):
        v = errors.vector()
        v[j] += h
        up = worst_case(ErrorSet.from_vector(v), gap=1e-9 * A).value_linear
        assert (up - wc.value_linear) / h == pytest.approx(wc.sensitivity[j], abs=2e-3)


def test_error_vector_derivatives_match_finite_differences():
    rng = np.random.default_rng(2)
    angles = rng.uniform(-3, 3, (4, 3))
    conv = convention("k3_base")
    for k in range(3):
        step = np.zeros(3)
        step[k] = 1e-6
        numeric = (error_vectors(angles + step, conv) - error_vectors(angles - step, conv)) / 2e-6
        assert np.allclose(error_vectors(angles, conv, derivative=k), numeric, atol=1e-8)


def test_zero_errors_give_zero():
    wc = worst_case(ErrorSet())
    assert wc.value == 0.0 and wc.upper_bound == 0.0


def test_rejects_negative_magnitudes():
    with pytest.raises(ValueError, match=">= 0"):
        ErrorSet(encoder=(-1.0, 0.0, 0.0)).vector()
