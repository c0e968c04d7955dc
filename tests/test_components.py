"""Every component system two ways: the plain-float fast path of its update (what simulation
runs) against its AutoDiffXd path (what linearization differentiates) at random states and
inputs, and its own disturbance records against what the system adds to its signal."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from ttdesign.design import load_design
from ttdesign.models.params import drive_budget_params, drive_params, ring_params
from ttdesign.models.systems.bearing import AirBearing, MagneticBearing
from ttdesign.models.systems.encoder import OpticalEncoder
from ttdesign.models.systems.inductosyn import Inductosyn
from ttdesign.models.systems.motor import InductionMotorDrive
from ttdesign.models.systems.transmission import SignalTransmission
from ttdesign.models.variants.bearings import air_bearing_params, magnetic_bearing_params
from ttdesign.models.variants.inductosyn import inductosyn_budget_params, inductosyn_params
from ttdesign.models.variants.optical_encoder import encoder_params

SAMPLES = 25


def _components_design():
    return load_design(
        overrides=[
            "simulation.disturbances=components",
            "motor.type=induction_laminated_copper",
            "bearing.type=magnetic",
        ]
    )


def _systems():
    """(label, double system, random inputs, random state) for every component with a fast path."""
    design = _components_design()
    rng = np.random.default_rng(0)
    peak = design.motor.peak_torque
    lin = magnetic_bearing_params(design, 2, 90.0, rng).linear_range
    angle = lambda r: r.uniform(-10.0, 10.0)  # noqa: E731  (rad, several turns)
    return [
        (
            "motor drive (Table 8 ripple and cogging)",
            InductionMotorDrive(drive_params(design, rng)),
            lambda r: {
                "torque_command": r.uniform(-1.5, 1.5) * peak,
                "true_angle": angle(r),
                "torque_noise": r.normal(0, 1e-4),
            },
            lambda r: [r.uniform(-1, 1) * peak, 0.0],
        ),
        (
            "motor drive (Eq. 8 budget ripple)",
            InductionMotorDrive(drive_budget_params(design, 0.7)),
            lambda r: {"torque_command": r.uniform(-1.5, 1.5) * peak, "true_angle": angle(r), "torque_noise": 0.0},
            lambda r: [r.uniform(-1, 1) * peak, 0.0],
        ),
        (
            "magnetic bearing",
            MagneticBearing(magnetic_bearing_params(design, 2, 90.0, rng)),
            lambda r: {"true_angle": angle(r), "true_rate": r.normal()},
            lambda r: None,  # the anchor is set relative to the angle below
        ),
        (
            "air bearing",
            AirBearing(air_bearing_params(design, 1)),
            lambda r: {"true_angle": angle(r), "true_rate": r.normal()},
            lambda r: [0.0],
        ),
        *[
            (
                kind.replace("_", " "),
                SignalTransmission(ring_params(design, kind, inertia=3.0)),
                lambda r: {"true_angle": r.uniform(-1e-3, 1e-3)},
                lambda r: [r.normal(0, 2e-5), 0.0, r.uniform(-1e-3, 1e-3)],
            )
            for kind in ("slip_rings", "roll_rings")
        ],
        (
            "Inductosyn (calibrated, quantized)",
            Inductosyn(inductosyn_params(load_design(overrides=["simulation.disturbances=components"]), rng)),
            lambda r: {"true_angle": angle(r), "sensor_noise": r.normal(0, 5e-8)},
            lambda r: [],
        ),
        (
            "optical encoder (4 heads)",
            OpticalEncoder(encoder_params(load_design(overrides=["sensor.optical_encoder.heads=4"]), rng)),
            lambda r: {"true_angle": angle(r), "sensor_noise": r.normal(0, 5e-8)},
            lambda r: [],
        ),
    ], lin


SYSTEMS, LINEAR_RANGE = _systems()


def _values(system, inputs: dict, state, autodiff: bool):
    context = system.CreateDefaultContext()
    wrap = (lambda v: AutoDiffXd(float(v))) if autodiff else float
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, [wrap(value)])
    if state is not None and context.num_discrete_state_groups():
        group = context.get_mutable_discrete_state(0)
        group.SetFromVector([wrap(v) for v in state])
    out = []
    if context.num_discrete_state_groups():
        update = system.EvalUniquePeriodicDiscreteUpdate(context)
        for g in range(update.num_groups()):
            out += list(update.get_vector(g).CopyToVector())
    for i in range(system.num_output_ports()):
        port = system.get_output_port(i)
        out += list(port.Eval(context))
    return np.array([v.value() if autodiff else v for v in out], dtype=float)


@pytest.mark.parametrize(("label", "system", "inputs", "state"), SYSTEMS, ids=[s[0] for s in SYSTEMS])
def test_fast_path_equals_autodiff_path(label, system, inputs, state):
    autodiff = system.ToAutoDiffXd()
    rng = np.random.default_rng(hash(label) % 2**32)
    for _ in range(SAMPLES):
        u = inputs(rng)
        x = state(rng)
        if label == "magnetic bearing":  # inside or beyond the linear range of the play element
            theta = u["true_angle"]
            x = [theta - rng.uniform(-3, 3) * LINEAR_RANGE, 0.0, rng.normal(0, 1e-7), rng.normal(0, 1e-6), 0.0]
        fast = _values(system, u, x, autodiff=False)
        slow = _values(autodiff, u, x, autodiff=True)
        scale = max(float(np.abs(fast).max()), 1e-300)
        np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-13 * scale, err_msg=label)


def _harmonic_sum(records, angle: float) -> float:
    return sum((d.phasor * np.exp(1j * d.order * angle)).real for d in records if d.kind == "harmonic")


def test_drive_adds_what_its_records_say():
    """Held at a steady command, the drive's axis torque less its lagged torque is the sum of
    its own harmonic records (Eq. 8 ripple B plus Table 8 ripple and cogging on the command)."""
    design = _components_design()
    for params in (drive_params(design, np.random.default_rng(4)), drive_budget_params(design, 1.3)):
        system = InductionMotorDrive(params)
        context = system.CreateDefaultContext()
        torque = 0.3 * params.peak_torque
        context.get_mutable_discrete_state(0).SetFromVector([torque, 0.0])
        system.GetInputPort("torque_command").FixValue(context, [torque / (1.0 + params.gain_error)])
        system.GetInputPort("torque_noise").FixValue(context, [0.0])
        records = params.disturbances(torque)
        assert [d.name for d in records if d.kind == "broadband"] == ["phi2"]
        for angle in np.linspace(0.0, 2 * math.pi, 13):
            system.GetInputPort("true_angle").FixValue(context, [angle])
            lagged, axis = system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).CopyToVector()
            assert lagged == pytest.approx(torque, rel=1e-12)
            assert axis - lagged == pytest.approx(_harmonic_sum(records, angle), abs=1e-15 * params.peak_torque)


@pytest.mark.parametrize("kind", ["inductosyn", "optical_encoder"])
def test_sensor_adds_what_its_records_say(kind):
    """Without noise and quantization, measured minus true angle is the sum of the sensor's own
    harmonic records (Eq. 9 for the Inductosyn's budget view, the heads' residual for the
    encoder); the broadband record is the noise the source feeds it."""
    if kind == "inductosyn":
        params = inductosyn_budget_params(load_design(), 0.4, 2.2)
        system = Inductosyn(params)
        resolution = 0.0
    else:
        params = encoder_params(load_design(overrides=["sensor.optical_encoder.heads=4"]), np.random.default_rng(9))
        params = type(params)(40, *[getattr(params, f) for f in ("heads", "orders")], params.sin_coefficients,
                              params.cos_coefficients, params.noise_rms)  # fmt: skip
        system = OpticalEncoder(params)
        resolution = params.resolution
    records = params.disturbances()
    assert [d.name for d in records if d.kind == "broadband"] == ["phi3"]
    assert len([d for d in records if d.kind == "harmonic"]) >= 6
    context = system.CreateDefaultContext()
    system.GetInputPort("sensor_noise").FixValue(context, [0.0])
    for angle in np.random.default_rng(1).uniform(0.0, 20.0, 25):
        system.GetInputPort("true_angle").FixValue(context, [angle])
        error = system.GetOutputPort("measured_angle").Eval(context)[0] - angle
        # within half a count, plus the roundoff of adding a 1e-7 rad error to a 10 rad angle
        assert error == pytest.approx(_harmonic_sum(records, angle), abs=0.5 * resolution + 4 * np.spacing(angle))
