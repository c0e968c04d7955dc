"""The 25-bit optical encoder: head averaging against its closed form, the paper's resolution,
peak errors and memory estimate, quantization, noise scaling, ports and AutoDiffXd."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from ttdesign.design import load_design, units
from ttdesign.models.systems.encoder import (
    OpticalEncoder,
    OpticalEncoderParams,
    averaged_error,
    peak_error_bound,
    point_by_point_memory_words,
    residual_coefficients,
    residual_orders,
    track_error,
)
from ttdesign.models.variants.optical_encoder import encoder_params

A = units.ARCSEC
ANGLES = np.array([0.0, 0.123, 1.0, 2.5, -0.7, 3 * math.pi / 2, 5.9, 12.3])


def random_params(heads: int, harmonics: int = 128, seed: int = 1) -> OpticalEncoderParams:
    """Arbitrary track coefficients (not from_design), so the averaging is tested on its own."""
    rng = np.random.default_rng(seed)
    a, b = rng.normal(0.0, A, (2, harmonics))
    return OpticalEncoderParams(25, heads, tuple(range(1, harmonics + 1)), tuple(a), tuple(b), 0.0)


def closed_form(theta, params, keep):
    """``sum a_k sin k theta + b_k cos k theta`` over the orders ``keep(k)`` accepts, term by term."""
    total = np.zeros_like(np.asarray(theta, dtype=float))
    for k, a, b in zip(params.orders, params.sin_coefficients, params.cos_coefficients, strict=True):
        if keep(k):
            total = total + a * np.sin(k * theta) + b * np.cos(k * theta)
    return total


@pytest.mark.parametrize("heads", [1, 2, 3, 5, 7, 12, 32, 100])
def test_heads_cancel_every_order_not_a_multiple_of_n(heads):
    """Averaging N evenly spaced heads keeps exactly the multiples of N (3, 5, 7, 12, 100 do not
    divide 128); the single-head error is the full sum."""
    params = random_params(heads)
    expected = closed_form(ANGLES, params, lambda k: k % heads == 0)
    assert np.allclose(averaged_error(ANGLES, params), expected, rtol=0, atol=1e-12 * A)
    assert np.allclose(track_error(ANGLES, params), closed_form(ANGLES, params, lambda k: True), atol=1e-12 * A)
    assert list(residual_orders(params)) == [k for k in range(1, 129) if k % heads == 0]
    orders, a, b = residual_coefficients(params)
    assert list(orders) == list(residual_orders(params))
    assert np.array_equal(a, np.asarray(params.sin_coefficients)[orders - 1])
    assert np.array_equal(b, np.asarray(params.cos_coefficients)[orders - 1])
    if heads > 1:  # the averaging removed something
        assert np.abs(averaged_error(ANGLES, params) - track_error(ANGLES, params)).max() > 0.1 * A


@pytest.mark.parametrize("heads", [2, 3, 4, 6, 8])
def test_a_pure_harmonic_vanishes_unless_n_divides_its_order(heads):
    for k in range(1, 25):
        params = OpticalEncoderParams(25, heads, (k,), (0.6 * A,), (-0.8 * A,), 0.0)
        single = 0.6 * A * np.sin(k * ANGLES) - 0.8 * A * np.cos(k * ANGLES)
        expected = single if k % heads == 0 else np.zeros_like(ANGLES)
        assert np.allclose(averaged_error(ANGLES, params), expected, rtol=0, atol=1e-13 * A)


def test_default_design_peak_errors(design):
    """Paper: ~1 arcsec peak for one head, below 0.05 arcsec with 32 heads. With k**-1 amplitudes
    over k = 1..128 the 32-head residual (orders 32, 64, 96, 128) is H_4 / (32 H_128) arcsec."""
    s = design.sensor.variants["optical_encoder"]
    assert (s.bits, s.heads, s.systematic_harmonics) == (25, 32, 128)
    params = encoder_params(design, np.random.default_rng(7))
    assert peak_error_bound(params, averaged=False) == pytest.approx(s.systematic_error, rel=1e-12)
    assert s.systematic_error == pytest.approx(1.0 * A)
    harmonic = sum(1.0 / k for k in range(1, 129))
    residual = peak_error_bound(params)
    assert residual == pytest.approx(A * (1 + 1 / 2 + 1 / 3 + 1 / 4) / (32 * harmonic), rel=1e-12)
    assert residual < 0.05 * A
    # The actual errors on a fine grid stay within the bounds; Parseval gives their mean square.
    theta = np.linspace(0.0, 2 * math.pi, 4096, endpoint=False)
    single, mean = track_error(theta, params), averaged_error(theta, params)
    assert np.abs(single).max() <= s.systematic_error
    assert np.abs(mean).max() <= residual
    amp2 = np.hypot(params.sin_coefficients, params.cos_coefficients) ** 2
    assert np.mean(single**2) == pytest.approx(amp2.sum() / 2, rel=1e-10)
    assert np.mean(mean**2) == pytest.approx(amp2[31::32].sum() / 2, rel=1e-10)


def test_from_design_amplitudes_phases_and_noise():
    design = load_design(overrides=["sensor.optical_encoder.harmonic_decay=2", "sensor.optical_encoder.heads=4"])
    s = design.sensor.variants["optical_encoder"]
    params = encoder_params(design, np.random.default_rng(3))
    amp = np.hypot(params.sin_coefficients, params.cos_coefficients)
    k = np.arange(1, 129)
    assert params.orders == tuple(k)
    assert np.allclose(amp * k**2, amp[0], rtol=1e-12)
    assert amp.sum() == pytest.approx(s.systematic_error, rel=1e-12)
    assert params.noise_rms == pytest.approx(0.005 * A / 2, rel=1e-12)
    assert params.heads == 4
    phase = np.arctan2(params.cos_coefficients, params.sin_coefficients) % (2 * math.pi)
    expected = np.random.default_rng(3).uniform(0.0, 2 * math.pi, 128)
    assert np.allclose(phase, expected, atol=1e-9)
    other = encoder_params(design, np.random.default_rng(4))
    assert other.sin_coefficients != params.sin_coefficients


def test_noise_is_head_noise_over_sqrt_heads(design):
    params = encoder_params(design, np.random.default_rng(0))
    s = design.sensor.variants["optical_encoder"]
    assert s.head_noise == pytest.approx(0.005 * A)
    assert params.noise_rms == pytest.approx(s.head_noise / math.sqrt(32), rel=1e-12)


def test_resolution_and_point_by_point_memory(design):
    """2^25 counts per revolution: 0.0386 arcsec; 1e-5 deg needs 36 million words."""
    params = encoder_params(design, np.random.default_rng(0))
    assert params.bits == 25
    assert params.resolution == 2 * math.pi / 2**25
    assert round(params.resolution / A, 4) == 0.0386
    assert point_by_point_memory_words(1e-5 * units.DEG) == 36_000_000
    assert point_by_point_memory_words(params.resolution) == 2**25
    assert point_by_point_memory_words(7 * units.DEG) == 52  # 51.43 rounds up


def fixed_context(system, theta, noise):
    context = system.CreateDefaultContext()
    system.get_input_port(0).FixValue(context, [theta])
    system.get_input_port(1).FixValue(context, [noise])
    return context


def test_ports_and_numeric_parameter(design):
    params = encoder_params(design, np.random.default_rng(0))
    system = OpticalEncoder(params)
    assert system.num_input_ports() == 2 and system.num_output_ports() == 1
    assert system.get_input_port(0).get_name() == "true_angle"
    assert system.get_input_port(1).get_name() == "sensor_noise"
    assert system.get_output_port(0).get_name() == "measured_angle"
    assert [p.size() for p in (system.get_input_port(0), system.get_input_port(1))] == [1, 1]
    assert system.get_output_port(0).size() == 1
    assert system.HasDirectFeedthrough(0, 0) and system.HasDirectFeedthrough(1, 0)
    context = fixed_context(system, 1.0, 0.0)
    assert context.num_numeric_parameter_groups() == 1
    _, a, b = residual_coefficients(params)
    assert np.array_equal(context.get_numeric_parameter(0).get_value(), np.r_[a, b])
    # zeroing the parameter removes the systematic error from the output
    context.get_mutable_numeric_parameter(0).SetFromVector(np.zeros(8))
    step = params.resolution
    assert system.get_output_port(0).Eval(context)[0] == pytest.approx(step * round(1.0 / step), abs=1e-15)


@pytest.mark.parametrize("heads", [32, 3, 1])
def test_output_is_quantized_to_one_count(design, heads):
    """measured = Q(theta + e_avg + noise): a whole number of 2 pi / 2^25 counts, within half a
    count of the unquantized value, and zero error with a table that has no surviving orders."""
    params = encoder_params(load_design(overrides=[f"sensor.optical_encoder.heads={heads}"]), np.random.default_rng(5))
    system = OpticalEncoder(params)
    step = 2 * math.pi / 2**25
    for theta, noise in zip(ANGLES, np.linspace(-3, 3, ANGLES.size) * params.noise_rms, strict=True):
        exact = theta + averaged_error(theta, params) + noise
        measured = system.get_output_port(0).Eval(fixed_context(system, theta, noise))[0]
        counts = measured / step
        assert abs(counts - round(counts)) < 1e-6
        assert abs(measured - exact) <= 0.5 * step * (1 + 1e-9)
        assert round(counts) == math.floor(exact / step + 0.5)


def test_no_surviving_orders():
    params = OpticalEncoderParams(25, 32, tuple(range(1, 17)), (A,) * 16, (A,) * 16, 0.0)
    system = OpticalEncoder(params)
    assert residual_orders(params).size == 0 and peak_error_bound(params) == 0.0
    step = params.resolution
    measured = system.get_output_port(0).Eval(fixed_context(system, 2.0, 0.0))[0]
    assert measured == pytest.approx(step * round(2.0 / step), abs=1e-15)
    ad = system.ToAutoDiffXd()
    out = ad.get_output_port(0).Eval(fixed_context(ad, AutoDiffXd(2.0, [1.0]), AutoDiffXd(0.0, [0.0])))[0]
    assert out.value() == measured and out.derivatives()[0] == 1.0


@pytest.mark.parametrize("heads", [32, 4])
def test_autodiff_slope_is_one_plus_error_slope(design, heads):
    """d measured / d theta = 1 + d e_avg / d theta, against the closed-form slope of the
    surviving orders and a central difference of the head-by-head average (within its h^2
    truncation bound); d measured / d noise = 1; the values match the double system."""
    params = encoder_params(load_design(overrides=[f"sensor.optical_encoder.heads={heads}"]), np.random.default_rng(2))
    system = OpticalEncoder(params)
    ad = system.ToAutoDiffXd()
    k = np.arange(1, 129)
    a, b = np.array(params.sin_coefficients), np.array(params.cos_coefficients)
    keep = k % heads == 0
    h = 1e-5
    fd_bound = h**2 * np.sum(k[keep] ** 3 * np.hypot(a, b)[keep])  # 6 times the h^2 |e'''| / 6 bound
    slopes = []
    for theta in (0.3, 2.0, 4.4, 5.1):
        noise = 0.002 * A
        context = fixed_context(ad, AutoDiffXd(theta, [1.0, 0.0]), AutoDiffXd(noise, [0.0, 1.0]))
        out = ad.get_output_port(0).Eval(context)[0]
        exact = np.sum(keep * k * (a * np.cos(k * theta) - b * np.sin(k * theta)))
        fd = (averaged_error(theta + h, params) - averaged_error(theta - h, params)) / (2 * h)
        assert out.derivatives()[0] - 1.0 == pytest.approx(exact, rel=1e-9, abs=1e-15)
        assert abs(out.derivatives()[0] - 1.0 - fd) <= fd_bound
        assert out.derivatives()[1] == 1.0
        assert out.value() == system.get_output_port(0).Eval(fixed_context(system, theta, noise))[0]
        # the plain functions take AutoDiffXd too
        e = averaged_error(AutoDiffXd(theta, [1.0]), params)
        assert e.value() == pytest.approx(averaged_error(theta, params), rel=1e-12, abs=1e-20)
        assert e.derivatives()[0] == pytest.approx(exact, rel=1e-9, abs=1e-15)
        slopes.append(exact)
    assert max(np.abs(slopes)) > 1e-7  # far above the 1e-15 resolution of the derivative checks


@pytest.mark.parametrize("heads", [1, 4, 32])
def test_the_closed_form_sees_the_averaged_heads(heads):
    """Components view with the optical encoder: the sensor's broadband source is Table 7's
    0.005 arcsec rms over sqrt(heads), and its harmonic sources are exactly the track orders
    the heads leave (multiples of N), with their unaveraged amplitudes."""
    from ttdesign.analysis.rate_stability import RateAnalyzer

    design = load_design(
        overrides=[
            "simulation.disturbances=components",
            "sensor.type=optical_encoder",
            f"sensor.optical_encoder.heads={heads}",
        ]
    )
    analyzer = RateAnalyzer(design)
    sources = [s for s in analyzer.sources(2, 10 * units.DEG) if s.input == "inner_sensor_noise"]
    noise = [s for s in sources if s.kind == "broadband"]
    assert len(noise) == 1 and noise[0].rms == pytest.approx(0.005 * A / math.sqrt(heads), rel=1e-12)
    orders = sorted(s.order for s in sources if s.kind == "harmonic")
    assert orders == [float(k) for k in range(heads, 129, heads)]
    params = analyzer.model.axes[2].sensor
    amplitude = dict(zip(params.orders, np.hypot(params.sin_coefficients, params.cos_coefficients), strict=True))
    for s in sources:
        if s.kind == "harmonic":
            assert s.amplitude == pytest.approx(amplitude[int(s.order)], rel=1e-12)
