"""The table Diagram: structure, names, SVG, and system-level behaviour against justified bounds."""

import html

import numpy as np
import pytest
from pydrake.math import RealDiscreteLyapunovEquation

from ttdesign.analysis.linearize import impulse_response, linearize_table, stable_part
from ttdesign.analysis.simulate import rate_commands, simulate
from ttdesign.design import load_design, units
from ttdesign.models.diagram import AXIS_INPUTS, AXIS_OUTPUTS, build_table_diagram, subsystem_names
from ttdesign.models.params import table_model
from ttdesign.models.plant import build_plant
from ttdesign.models.systems.feedforward import ComputedTorqueFeedforward
from ttdesign.report.pipeline import write_diagram_svg

AXES = ("outer", "middle", "inner")


@pytest.fixture(scope="module")
def table(design):
    return build_table_diagram(table_model(design), rate_commands(design, [0.0, 0.0, 0.0]), "simulate")


def test_axis_servo_ports(table):
    for axis, handles in zip(AXES, table.axes, strict=True):
        servo = handles.diagram
        assert servo.get_name() == f"{axis} axis servo"
        assert [servo.get_input_port(i).get_name() for i in range(servo.num_input_ports())] == list(AXIS_INPUTS)
        assert [servo.get_output_port(i).get_name() for i in range(servo.num_output_ports())] == list(AXIS_OUTPUTS)
        assert all(servo.get_input_port(i).size() == 1 for i in range(servo.num_input_ports()))
        assert all(servo.get_output_port(i).size() == 1 for i in range(servo.num_output_ports()))


def test_every_axis_has_the_fig4_components(table):
    names = subsystem_names(table.diagram)
    for axis in AXES:
        for part in (
            "Inductosyn",
            "state estimator (l1, l2)",
            "servo G_p, G_R",
            "ac induction motor drive",
            "magnetic bearing",
            "roll rings",
            "command generator",
        ):
            assert f"{axis} {part}" in names
    assert "noise sources dc, N2, N3 (phi1, phi2, phi3)" in names
    assert "gimbals (MultibodyPlant, SDF)" in names
    assert "unbalance feedforward" in names


def test_svg_names_every_subsystem(table, tmp_path):
    path = write_diagram_svg(table.diagram, tmp_path / "table.svg")
    text = path.read_text()
    assert text.lstrip().startswith(("<?xml", "<svg")) and text.rstrip().endswith("</svg>")
    plain = html.unescape(text)
    for name in subsystem_names(table.diagram, max_depth=2):
        if name.startswith("log"):
            continue
        assert name in plain, name


def test_three_axes_at_10_dps_track_within_the_linear_bound(design):
    """A 2 s simulation at 10 deg/s on all three axes. Bound: the linearized loop's L1 gain
    (sum of |impulse response|, Drake's AutoDiffXd linearization) from joint torque to angle
    and rate, times the largest coupling torque along the commanded motion (Coriolis and
    centrifugal terms and the unbalance the feedforward leaves, from Drake's dynamics), plus
    6 sigma of the noise-driven jitter (Lyapunov). Any signal that peak-bounded gives an output
    within it, so the simulation must stay inside."""
    rate = 10 * units.DEG
    rates = [rate] * 3
    q0 = np.array(design.rate_test.hold_angles)
    model = table_model(design)
    lin = linearize_table(model, q0, rates)
    torque_inputs = [f"{a}_torque_noise" for a in AXES]
    outputs = [f"state[{i}]" for i in range(6)]
    h = impulse_response(stable_part(lin.select(torque_inputs, outputs)), 30000)
    gain = np.abs(h).sum(axis=0)
    assert (np.abs(h[-1000:]).sum(axis=0) <= 1e-9 * gain).all()  # the response has died out
    plant = build_plant(design)
    context = plant.CreateDefaultContext()
    f, t = design.servo.unbalance_compensation, design.simulation.servo_period
    coupling = []
    for k in range(int(2.0 / t) + 1):
        plant.SetPositions(context, q0 + np.array(rates) * k * t)
        plant.SetVelocities(context, rates)
        coupling.append((1 - f) * plant.CalcGravityGeneralizedForces(context) - plant.CalcBiasTerm(context))
    peak = np.abs(np.array(coupling)).max(axis=0)
    names = [f"{a.name}_{x}" for a in model.axes for x in ("sensor_noise", "torque_noise", "commanded_angle")]
    rms = np.array([v for a in model.axes for v in (a.sensor_noise_rms, a.torque_noise_rms, a.command_noise_rms)])
    noise = stable_part(lin.select(names, outputs))
    p = RealDiscreteLyapunovEquation(noise.A.T, noise.B @ np.diag(rms**2) @ noise.B.T)
    sigma = np.sqrt(np.diag(noise.C @ p @ noise.C.T + noise.D @ np.diag(rms**2) @ noise.D.T))
    bound = gain @ peak + 6 * sigma

    result = simulate(design, rates, 2.0)
    angle_error = np.abs(result.angle - result.signals["commanded_angle"]).max(axis=0)
    rate_error = np.abs(result.rate - rate).max(axis=0)
    assert (angle_error <= bound[:3]).all(), (angle_error / units.ARCSEC, bound[:3] / units.ARCSEC)
    assert (rate_error <= bound[3:]).all(), (rate_error / rate * 1e6, bound[3:] / rate * 1e6)
    # And the bound is informative: tens of arcsec, not degrees (the axes do track).
    assert (bound[:3] < 200 * units.ARCSEC).all()
    mean_rate = (result.angle[-1] - result.angle[0]) / (result.time[-1] - result.time[0])
    assert np.abs(mean_rate / rate - 1).max() < 2e-3


@pytest.mark.slow
def test_slip_rings_stick_slip_that_roll_rings_avoid():
    """At 0.001 deg/s the slip rings' breakaway (40 in-oz) above running (20 in-oz) friction,
    against the servo's integral action, makes the inner axis stick and lurch; roll rings (1 in-oz,
    no breakaway peak) turn smoothly."""
    rate = 0.001 * units.DEG
    out = {}
    for kind in ("slip_rings", "roll_rings"):
        design = load_design(overrides=[f"signal_transmission.type={kind}"])
        result = simulate(design, [0.0, 0.0, rate], 12.0)
        v = result.rate[2048:, 2]
        out[kind] = v
    slip, roll = out["slip_rings"], out["roll_rings"]
    # Stuck: held by the brushes, the axis only creeps (the bristles' presliding deflection
    # grows as the torque builds up), well below the commanded rate, most of the time ...
    assert np.mean(np.abs(slip) < 0.5 * rate) > 0.5
    # ... and then slips at tens of times the commanded rate.
    assert np.abs(slip).max() > 20 * rate
    # Roll rings follow the command all the time.
    assert np.mean(np.abs(roll) < 0.5 * rate) == 0.0
    assert np.abs(roll - rate).max() < 0.5 * rate


# -- computed-torque feedforward ------------------------------------------------------------------


def test_computed_torque_is_drakes_mass_matrix_and_bias_term(design):
    """The feedforward system (inverse dynamics less gravity compensation) against two other
    routines of the same plant: ``M(q) a + C(q, v) v`` from ``CalcMassMatrix`` and
    ``CalcBiasTerm`` at random states and accelerations."""
    plant = build_plant(design)
    system = ComputedTorqueFeedforward(plant)
    context = system.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, v, a = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3), rng.uniform(-5, 5, 3)
        system.GetInputPort("commanded_angles").FixValue(context, q)
        system.GetInputPort("commanded_rates").FixValue(context, v)
        system.GetInputPort("commanded_accelerations").FixValue(context, a)
        plant.SetPositions(plant_context, q)
        plant.SetVelocities(plant_context, v)
        expected = plant.CalcMassMatrix(plant_context) @ a + plant.CalcBiasTerm(plant_context)
        got = system.GetOutputPort("torque_feedforward").Eval(context)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


def _coupling_error(overrides, window=0.0):
    """Largest angle error per axis (rad) of 2 s at 10 deg/s on all three axes (seed of the
    design) from ``window`` s on."""
    result = simulate(load_design(overrides=overrides), [10 * units.DEG] * 3, 2.0)
    late = result.time >= window
    return np.abs(result.angle[late] - result.signals["commanded_angle"][late]).max(axis=0)


@pytest.mark.parametrize(
    ("overrides", "window"),
    [
        ([], 0.0),  # the default design: 9, 19, 42 arcsec without
        (["servo.unbalance_compensation_fraction=1"], 1.0),  # gravity all fed forward, once settled
        (["estimator.kind=three_state"], 0.0),  # the disturbance estimate takes part of it already
    ],
)
def test_computed_torque_cuts_the_three_axis_coupling_error_tenfold(overrides, window):
    """With all three axes turning the gimbals' Coriolis and gyroscopic torques (0.085 N m at
    10 deg/s) set the angle error; the computed-torque feedforward of the commanded motion
    cancels them on the model of the plant, which the simulation's gimbals are: the largest
    angle error falls at least tenfold on every axis, same design, seed and run. The second case
    compares the settled second half with the whole unbalance fed forward (the 10 % of gravity
    the default leaves is not coupling)."""
    without = _coupling_error(overrides, window)
    with_ct = _coupling_error([*overrides, "servo.computed_torque_feedforward=true"], window)
    assert (with_ct * 10 <= without).all(), (without / units.ARCSEC, with_ct / units.ARCSEC)


def test_computed_torque_changes_neither_the_paper_diagram_nor_its_linear_model(design):
    """Off (the default) the Diagram has no feedforward system; on, the feedforward follows the
    commanded motion, outside the loop: the linearized loop is the same."""
    off = subsystem_names(build_table_diagram(table_model(design), rate_commands(design, [0.0] * 3)).diagram)
    on_design = load_design(overrides=["servo.computed_torque_feedforward=true"])
    on = subsystem_names(build_table_diagram(table_model(on_design), rate_commands(on_design, [0.0] * 3)).diagram)
    assert "computed-torque feedforward" in on and "computed-torque feedforward" not in off
    rates = [0.0, 0.0, 10 * units.DEG]
    a = linearize_table(table_model(design), design.rate_test.hold_angles, rates)
    b = linearize_table(table_model(on_design), design.rate_test.hold_angles, rates)
    np.testing.assert_array_equal(a.A, b.A)
    np.testing.assert_array_equal(a.B, b.B)
