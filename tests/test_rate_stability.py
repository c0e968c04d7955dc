"""Rate stability (Eq. 5-9): closed form against simulation, the 1-deg cancellation, Table 2."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from ttdesign.analysis.rate_simulation import IntervalAccumulator, StreamingAutocorrelator, simulate_point
from ttdesign.analysis.rate_stability import RateAnalyzer, broadband_only, eq6_average_ppm
from ttdesign.analysis.simulate import simulate
from ttdesign.cli import main
from ttdesign.design import load_design, units, with_overrides
from ttdesign.models.params import table_model
from ttdesign.models.plant import build_plant

DEG = units.DEG


@pytest.fixture(scope="module")
def analyzer(design):
    return RateAnalyzer(design)


def _agree(closed, simulated, ci):
    assert abs(closed - simulated) <= ci, (closed, simulated, ci)


def test_closed_form_matches_simulation_low_rate():
    """0.001 deg/s, inner axis. Harmonics at this rate have periods of hours (the 1440-speed one
    250 s, the unbalance 100 h): no simulation can average them, so both sides keep only the
    broadband noises (harmonics removed, the package balanced)."""
    design = load_design(overrides=["structure.test_package_unbalance_inlb=0"])
    model = broadband_only(table_model(design))
    closed = RateAnalyzer(design, model).analyze(2, 0.001 * DEG)
    assert {c.source.kind for c in closed.contributions} == {"broadband"}
    sim = simulate_point(design, 2, 0.001 * DEG, 20.0, batches=10, model=model)
    _agree(closed.instantaneous_ppm, sim.instantaneous_ppm, sim.instantaneous_ppm_ci)
    _agree(closed.position_jitter, sim.position_jitter, sim.position_jitter_ci)


@pytest.mark.parametrize(("rate_dps", "batch_s"), [(64.0, 5.625), (128.0, 2.8125)])
def test_closed_form_matches_simulation_with_every_source(design, analyzer, rate_dps, batch_s):
    """Mid and high rate, all Table 4 sources and the unbalance residual. At 64 and 128 deg/s
    1 deg is exactly 16 and 8 servo periods, and a batch spans one revolution (the slowest
    harmonic). One simulation realises one set of the random phases: the closed form for those
    phases (same-frequency harmonics added as phasors) must agree; the phase-averaged metric
    is reported as well and is close."""
    closed = analyzer.analyze(2, rate_dps * DEG)
    pos, rate_var, interval_var = closed.coherent_totals()
    sim = simulate_point(design, 2, rate_dps * DEG, 4 * batch_s, batches=4)
    rate = rate_dps * DEG
    _agree(math.sqrt(rate_var) / rate * 1e6, sim.instantaneous_ppm, sim.instantaneous_ppm_ci)
    _agree(math.sqrt(pos), sim.position_jitter, sim.position_jitter_ci)
    _agree(math.sqrt(interval_var) / design.rate_test.interval * 1e6, sim.interval_ppm, sim.interval_ppm_ci)
    assert closed.instantaneous_ppm == pytest.approx(sim.instantaneous_ppm, rel=0.02)


def test_360_speed_harmonic_cancels_over_one_degree(design):
    """Only the 360-speed harmonic: over exactly 1 deg it returns to the same phase, so the
    interval statistic is zero (closed form, and a simulation at 8 deg/s where 1 deg is 128
    samples), while Eq. 6 (jitter / 1 deg) is not."""
    only_c1 = load_design(
        overrides=[f"rate_budget.{k}=0" for k in ("A0", "A1", "A2", "C2", "C3", "B")]
        + ["structure.test_package_unbalance_inlb=0"]
    )
    result = RateAnalyzer(only_c1).analyze(2, 10 * DEG)
    c1 = next(c for c in result.contributions if c.source.name == "C1")
    assert c1.position_variance > 0
    assert c1.interval_variance <= 1e-24 * c1.position_variance
    assert eq6_average_ppm(math.sqrt(c1.position_variance), result.interval) > 0.1

    model = table_model(only_c1)
    quiet = [
        dataclasses.replace(
            a,
            command_noise_rms=0.0,
            sensor=dataclasses.replace(a.sensor, noise_rms=0.0),
            drive=dataclasses.replace(a.drive, noise_rms=0.0),
        )
        for a in model.axes
    ]
    model = dataclasses.replace(model, axes=tuple(quiet))
    sim = simulate_point(only_c1, 2, 8 * DEG, 4.0, batches=2, model=model)
    assert sim.average_ppm > 0.1
    assert sim.interval_ppm < 1e-4 * sim.average_ppm


def test_eq6_is_jitter_over_the_interval_table2(paper, design, analyzer):
    """Table 2: 3e-5 deg of jitter over 1 deg is 30 ppm, 1e-4 deg is 100 ppm; the tool's
    average rate stability is its own jitter over theta0 by the same relation."""
    table2 = paper["table2"]
    for jitter_deg, ppm in zip(
        table2["position_jitter_0_001dps_deg"],
        table2["average_rate_stability_0_001dps_1deg_ppm"],
        strict=True,
    ):
        assert eq6_average_ppm(jitter_deg * DEG, 1.0 * DEG) == pytest.approx(ppm, rel=1e-12)
    result = analyzer.analyze(0, 0.001 * DEG)
    assert result.average_ppm == pytest.approx(result.position_jitter / design.rate_test.interval * 1e6)


def test_long_interval_statistic_tends_to_sqrt2_jitter(analyzer):
    """At 0.001 deg/s, 1 deg takes 1000 s, far beyond the loop's correlation time: for the
    broadband part R(T) = 0 and the interval statistic is sqrt(2) x the jitter over theta0."""
    result = analyzer.analyze(2, 0.001 * DEG)
    for c in result.contributions:
        if c.source.kind == "broadband":
            assert c.interval_variance == pytest.approx(2 * c.position_variance, rel=1e-9)


def test_ripple_contribution_scales_with_B(design):
    """The closed form is linear in each budget: doubling B doubles its rms contribution."""
    base = RateAnalyzer(design).analyze(1, 5 * DEG)
    doubled = RateAnalyzer(load_design(overrides=["rate_budget.B=1e-4"])).analyze(1, 5 * DEG)
    b1 = base.ppm_by_source("interval")["B"]
    b2 = doubled.ppm_by_source("interval")["B"]
    assert b2 == pytest.approx(2 * b1, rel=1e-9)
    assert b1 > 0


def test_aliasing_of_the_1440_speed_harmonic(analyzer):
    """At 200 deg/s the 4n = 1440-speed harmonic is at 800 Hz; sampled at 1024 Hz it folds to 224 Hz."""
    result = analyzer.analyze(2, 200 * DEG)
    c3 = next(c for c in result.contributions if c.source.name == "C3")
    assert c3.frequency == pytest.approx(800.0, rel=1e-6)
    assert c3.aliased_frequency == pytest.approx(224.0, rel=1e-6)


def test_streaming_autocorrelator_matches_batch_and_stays_bounded():
    rng = np.random.default_rng(0)
    x = np.convolve(rng.standard_normal(20000), np.ones(5) / 5, mode="same") + 0.3
    corr = StreamingAutocorrelator(50)
    for chunk in np.array_split(x, 37):
        corr.push(chunk)
        assert corr._tail.size <= 49  # memory: the window, not the run
    m = x.mean()
    direct = np.array([np.mean((x[k:] - m) * (x[: x.size - k] - m)) for k in range(50)])
    assert corr.autocorrelation() == pytest.approx(direct, rel=1e-3, abs=1e-6)
    acc = IntervalAccumulator(17)
    for chunk in np.array_split(x, 11):
        acc.push(chunk)
    diff = x[17:] - x[:-17]
    assert acc.variance() == pytest.approx(diff.var(), rel=1e-12)
    assert acc.count == diff.size


def test_rate_cli_json_and_bad_rates(capsys):
    assert main(["rate", "--axis", "middle", "--rate", "10", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in (
        "instantaneous_rate_stability_ppm",
        "position_jitter_arcsec",
        "average_rate_stability_ppm",
        "interval_rate_stability_ppm",
        "contributions",
    ):
        assert key in data
    assert set(data["contributions"]) >= {"phi1", "phi2", "phi3", "B", "A0", "A1", "A2", "C1", "C2", "C3"}
    total = math.sqrt(sum(c["interval_ppm"] ** 2 for c in data["contributions"].values()))
    assert total == pytest.approx(data["interval_rate_stability_ppm"], rel=1e-9)  # variances add
    for bad in ("0", "300", "-0.0001", "nan"):
        assert main(["rate", "--rate", bad]) == 2
        err = capsys.readouterr().err
        assert "allowed: +-0.001 to 200 deg/s" in err and err.count("\n") == 1


def test_sweep_writes_the_fig6_table(tmp_path, capsys):
    assert main(["sweep", "--out", str(tmp_path / "sweep")]) == 0
    capsys.readouterr()
    lines = (tmp_path / "sweep" / "fig6_sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 25 * 3
    assert (tmp_path / "sweep" / "fig6.png").stat().st_size > 10000


def test_fig5_study_writes_autocorrelation_and_allan(tmp_path):
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("fig5_study", root / "studies" / "fig5_autocorrelation.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "fig5"
    assert module.main(["--out", str(out), "--duration", "3"]) == 0
    for name in ("fig5.png", "fig5_autocorrelation.csv", "fig5_summary.csv", "allan.csv", "allan.png"):
        assert (out / name).stat().st_size > 0
    rows = (out / "fig5_autocorrelation.csv").read_text().splitlines()
    assert len(rows) == 1 + 1025  # lags 0..1 s at the servo period
    with (out / "fig5_summary.csv").open(newline="") as f:
        summary = {row["quantity"]: row for row in csv.DictReader(f)}
    closed_inst = float(summary["instantaneous rate stability (Eq. 5), ppm"]["closed_form"])
    r0 = float(rows[1].split(",")[2])
    assert r0 == pytest.approx(closed_inst**2, rel=1e-9)  # R(0) is the Eq. 5 variance


ITEMS = ("B", "phi1", "phi2", "phi3", "A0", "A1", "A2", "C1", "C2", "C3")


@pytest.fixture(scope="module")
def full_run(design):
    analyzer = RateAnalyzer(design)
    return {rate: analyzer.analyze(2, rate) for rate in (0.01 * units.DEG, 1.0 * units.DEG, 150 * units.DEG)}


@pytest.mark.parametrize("item", ITEMS)
def test_zeroing_one_budget_item_isolates_the_others(design, full_run, item):
    """An engineer looks at one source alone by zeroing the others (or one): the loop does not
    change (the estimator has noise settings of its own), so with ``item`` at zero every other
    source contributes exactly what it did in the full run and ``item`` nothing."""
    analyzer = RateAnalyzer(load_design(overrides=[f"rate_budget.{item}=0"]))
    for rate, full in full_run.items():
        zeroed = {c.source.name: c.interval_variance for c in analyzer.analyze(2, rate).contributions}
        for c in full.contributions:
            expected = 0.0 if c.source.name == item else c.interval_variance
            assert zeroed.get(c.source.name, 0.0) == pytest.approx(expected, rel=1e-9, abs=1e-30), c.source.name


def test_every_item_zero_but_one_is_that_source_alone(design, full_run):
    """Every Table 4 item zero but phi3: the total (the tuner's fast path) is phi3 and the
    gravity unbalance the feedforward leaves (not a Table 4 item), as in the full run."""
    others = [f"rate_budget.{k}=0" for k in ITEMS if k != "phi3"]
    analyzer = RateAnalyzer(load_design(overrides=others))
    for rate, full in full_run.items():
        alone = analyzer.interval_ppm(2, rate)
        by = full.ppm_by_source("interval")
        assert alone == pytest.approx(math.hypot(by["phi3"], by["unbalance"]), rel=1e-9)


# -- the design options: what the closed form sees ------------------------------------------------

COMPONENTS = ["simulation.disturbances=components"]


@pytest.mark.parametrize("kind", ["two_state", "three_state"])
def test_ripple_compensation_scales_the_ripple_contributions_by_the_residual_squared(kind):
    """Components view (Table 8 ripple and cogging of the drive): residual r leaves r times
    each ripple phasor, so its contributions are r^2 times the uncompensated ones (every metric)
    and the other sources' are unchanged; r = 0 removes them; the analyzer's retune (no new
    linearization) gives the same as a new analyzer."""
    base = load_design(overrides=[*COMPONENTS, f"estimator.kind={kind}"])
    analyzer = RateAnalyzer(base)
    rate = 10 * DEG
    full = {c.source.name: c for c in analyzer.analyze(2, rate).contributions}
    assert {"B", "cogging"} <= set(full)
    for residual in (0.0, 0.4):
        variant = with_overrides(base, [f"motor.ripple_compensation_residual={residual}"])
        analyzer.retune(variant)
        for result in (analyzer.analyze(2, rate), RateAnalyzer(variant).analyze(2, rate)):
            left = {c.source.name: c for c in result.contributions}
            for name, c in full.items():
                if name in ("B", "cogging"):
                    if residual == 0.0:
                        assert name not in left
                        continue
                    scale = residual**2
                else:
                    scale = 1.0
                for metric in ("position_variance", "rate_variance", "interval_variance"):
                    assert getattr(left[name], metric) == pytest.approx(scale * getattr(c, metric), rel=1e-9)


def test_ripple_compensation_in_the_simulated_diagram():
    """The Diagram at 10 deg/s on the inner axis, components view, every other source at 64
    cycles/rev silenced (noises, unbalance, sensor drift): the angle error's 64 cycles/rev
    component is the closed form's ripple response without compensation, and gone (below 2 % of
    it: what the startup and the 128-cycle cogging leak into the fit) with residual 0."""
    quiet = [
        *COMPONENTS,
        "rate_budget.phi1=0",
        "motor.noise_ftlb_rms=0",
        "sensor.inductosyn.drive_noise_arcsec_rms=0",
        "sensor.inductosyn.thermal_noise_arcsec_rms=0",
        "sensor.inductosyn.long_term_stability_arcsec=0",
        "structure.test_package_unbalance_inlb=0",
    ]
    rate = 10 * DEG
    amplitude = {}
    for residual in (1.0, 0.0):
        design = load_design(overrides=[*quiet, f"motor.ripple_compensation_residual={residual}"])
        result = simulate(design, [0.0, 0.0, rate], 3.0)
        keep = result.time >= 0.5
        theta = result.angle[keep, 2]
        error = theta - result.signals["commanded_angle"][keep, 2]
        whole = (theta - theta[0]) < math.floor((theta[-1] - theta[0]) * 64 / (2 * math.pi)) * 2 * math.pi / 64
        theta, error = theta[whole], error[whole]
        basis = np.column_stack([np.ones_like(theta), theta - theta[0], np.sin(64 * theta), np.cos(64 * theta)])
        coef, *_ = np.linalg.lstsq(basis, error, rcond=None)
        amplitude[residual] = math.hypot(coef[2], coef[3])
        if residual == 1.0:
            closed = RateAnalyzer(design).analyze(2, rate)
            ripple = next(c for c in closed.contributions if c.source.name == "B")
            assert amplitude[1.0] == pytest.approx(abs(ripple.response[0]), rel=0.05)
    assert amplitude[0.0] < 0.02 * amplitude[1.0]


def test_the_closed_form_operating_points_carry_no_coupling_torque(design):
    """The closed form turns one axis at a time: each gimbal turns about a principal axis of
    everything it carries, so Drake's bias term (Coriolis, centrifugal, gyroscopic) is zero to
    roundoff there, even at 200 deg/s, and the computed-torque feedforward (the three-axis
    motion's remedy) has nothing to cancel: the closed form is the same with it."""
    plant = build_plant(design)
    context = plant.CreateDefaultContext()
    hold = np.array(design.rate_test.hold_angles)
    for axis in range(3):
        for angle in np.linspace(0.0, 2 * math.pi, 13):
            q, v = hold.copy(), np.zeros(3)
            q[axis], v[axis] = angle, 200 * DEG
            plant.SetPositions(context, q)
            plant.SetVelocities(context, v)
            assert np.abs(plant.CalcBiasTerm(context)).max() < 1e-12 * design.rate_budget.phi2
    on = RateAnalyzer(with_overrides(design, ["servo.computed_torque_feedforward=true"]))
    assert on.interval_ppm(2, 10 * DEG) == RateAnalyzer(design).interval_ppm(2, 10 * DEG)


def test_the_unbalance_fraction_is_a_variable_of_the_closed_form(design):
    """``servo.unbalance_compensation_fraction`` changes a source, not the loop: the retuned
    analyzer (no new linearization) gives what a new one does, and the unbalance contribution
    is quadratic in the fraction (gravity less f times the sampled feedforward), so three
    fractions give it at any fourth."""
    analyzer = RateAnalyzer(design)
    rate = 20 * DEG

    def unbalance(f):
        variant = with_overrides(design, [f"servo.unbalance_compensation_fraction={f}"])
        analyzer.retune(variant)
        got = next(c for c in analyzer.analyze(2, rate).contributions if c.source.name == "unbalance")
        return got.interval_variance, variant

    values = {}
    for f in (0.0, 0.5, 1.0, 0.8):
        values[f], variant = unbalance(f)
    fresh = RateAnalyzer(variant).analyze(2, rate)
    assert values[0.8] == pytest.approx(
        next(c for c in fresh.contributions if c.source.name == "unbalance").interval_variance, rel=1e-12
    )
    quadratic = np.polyfit([0.0, 0.5, 1.0], [values[0.0], values[0.5], values[1.0]], 2)
    assert np.polyval(quadratic, 0.8) == pytest.approx(values[0.8], rel=1e-9)
    assert values[0.0] > values[0.5] > values[1.0] > 0.0
