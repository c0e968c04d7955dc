"""What the tuner evaluates at a candidate loop of one axis, with exact gradients.

A candidate is a vector of log knobs (:class:`ttdesign.optimization.loop_gains.LoopGains`): the
position-loop bandwidth, the rate-loop bandwidth, the integral corner (Hz), the estimator's
torque-noise weight (and, three-state, the disturbance's random walk). Its controller is
known in closed form (:func:`ttdesign.analysis.closed_loop.controller_matrices`); so are the
derivatives of the controller's matrices with respect to each knob: by a complex step (the
servo's coefficients and the two-state Kalman gains are analytic in the knobs, so the
imaginary part of one complex evaluation is the derivative to roundoff) and, for the
three-state Kalman gains, by differentiating the Riccati equation (``dP = F dP F' + dQ``).

The closed loops are assembled around the axis's plant, linearized once
(:class:`ttdesign.analysis.rate_stability.LoopSweep`), so a candidate costs matrix algebra:
the interval rate stability at every sweep rate with its gradient (reverse mode), the loop's
margin and bandwidth slacks with theirs (at the frequency where each is least: the envelope
theorem), and the peak torque with its (a sensitivity simulation).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ttdesign.analysis.closed_loop import Controller, check_stable, close_loop, controller_matrices
from ttdesign.analysis.interval import power_rows, power_rows_reverse
from ttdesign.analysis.linearize import LinearModel, simulate_linear
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.analysis.torque_demand import (
    TORQUE_SECONDS,
    holding_torque,
    parabolic_command,
    peak_torque_of,
    torque_model,
)
from ttdesign.design import Design, units
from ttdesign.models.diagram import AXIS_NAMES
from ttdesign.models.systems.estimator import (
    EstimatorParams,
    alpha_beta_gains,
    kalman_gains,
    model_matrices,
    tracking_index,
)
from ttdesign.models.systems.servo import ServoParams

__all__ = [
    "KNOB_NAMES",
    "AxisEvaluator",
    "LoopValues",
    "controller_at",
    "controller_derivatives",
]

#: The knobs, in the order of the candidate vector (the last one for the three-state only).
KNOB_NAMES = (
    "position_bandwidth_hz",
    "rate_bandwidth_hz",
    "integral_hz",
    "process_noise_scale",
    "disturbance_noise_ftlb_per_s",
)
#: Complex-step size (the derivative comes from the imaginary part alone: no cancellation).
COMPLEX_STEP = 1e-30


def _servo(design: Design, axis: int, inertia: float, kind: str, x) -> ServoParams:
    two_pi = 2 * math.pi
    return ServoParams(
        design.simulation.servo_period,
        inertia,
        two_pi * np.exp(x[0]),
        two_pi * np.exp(x[1]),
        two_pi * np.exp(x[2]),
        design.motor.peak_torque,
        kind == "two_state",
    )


def _variances(design: Design, axis: int, kind: str, x):
    """Torque, sensor and disturbance variances of the Kalman design at knobs ``x``."""
    est, t = design.estimator, design.simulation.servo_period
    q = est.design_torque_noise[axis] ** 2 * np.exp(x[3])
    r = est.design_sensor_noise[axis] ** 2 * est.measurement_noise_scale[axis]
    qd = (np.exp(x[4]) * units.FT_LB) ** 2 * t if kind == "three_state" else 0.0
    return q, r, qd


def _estimator(design: Design, axis: int, inertia: float, kind: str, x) -> EstimatorParams:
    t = design.simulation.servo_period
    q, r, qd = _variances(design, axis, kind, x)
    if kind == "two_state":
        gains = alpha_beta_gains(t, tracking_index(t, inertia, q, r))
    else:
        gains, _ = kalman_gains(t, inertia, float(np.real(q)), r, kind, float(np.real(qd)))
    return EstimatorParams(t, inertia, kind, tuple(gains), q, r, qd)


def controller_at(design: Design, axis: int, inertia: float, kind: str, x: np.ndarray) -> Controller:
    """The controller of ``axis`` at log knobs ``x`` (:data:`KNOB_NAMES`)."""
    return controller_matrices(_servo(design, axis, inertia, kind, x), _estimator(design, axis, inertia, kind, x))


def _three_state_gain_derivatives(design: Design, axis: int, inertia: float, x: np.ndarray) -> list[np.ndarray]:
    """d(Kalman gain)/d(knob 3, knob 4) of the three-state filter: the Riccati solution moves
    by ``dP = F dP F' + dQ``, ``F = A - A L C`` the prior's error dynamics (the derivative with
    respect to the gain vanishes at the optimum), and ``L = P c / (c P c + r)``."""
    t = design.simulation.servo_period
    q, r, qd = (float(v) for v in _variances(design, axis, "three_state", x))
    gain, p = kalman_gains(t, inertia, q, r, "three_state", qd)
    a, b, c = model_matrices(t, inertia, "three_state")
    f = a - np.outer(a @ gain, c)
    n = len(gain)
    dq_torque = q * np.outer(b, b)  # q grows as exp(x3)
    dq_disturbance = np.zeros((n, n))
    dq_disturbance[2, 2] = 2.0 * qd  # qd grows as exp(2 x4)
    s = c @ p @ c + r
    out = []
    for dq in (dq_torque, dq_disturbance):
        dp = np.linalg.solve(np.eye(n * n) - np.kron(f, f), dq.ravel()).reshape(n, n)
        out.append(dp @ c / s - (p @ c) * (c @ dp @ c) / s**2)
    return out


def controller_derivatives(design: Design, axis: int, inertia: float, kind: str, x: np.ndarray) -> list[Controller]:
    """The derivative of each of the controller's matrices with respect to each knob."""
    h = COMPLEX_STEP
    out = []
    servo = _servo(design, axis, inertia, kind, x)
    estimator = _estimator(design, axis, inertia, kind, x)
    for j in range(x.size):
        step = x.astype(complex)
        step[j] += 1j * h
        if j < 3:  # servo knobs: the estimator is unchanged
            k = controller_matrices(_servo(design, axis, inertia, kind, step), estimator)
        elif kind == "two_state":
            k = controller_matrices(servo, _estimator(design, axis, inertia, kind, step))
        else:
            dgain = _three_state_gain_derivatives(design, axis, inertia, x)[j - 3]
            gains = tuple(np.array(estimator.gains) + 1j * h * dgain)
            k = controller_matrices(servo, dataclasses.replace(estimator, gains=gains))
        out.append(Controller(*(np.imag(m) / h for m in (k.A, k.B, k.C, k.D))))
    return out


@dataclasses.dataclass
class LoopValues:
    """The tuner's functions at one candidate (SI), and their gradients (rows per knob) when
    asked: interval ppm per sweep rate, margin and bandwidth slacks, peak torque."""

    ppm: np.ndarray
    margin_slack: float
    bandwidth_slack: float
    peak_torque: float
    loop: LinearModel  #: the closed loop at the margin rate
    margin_model: LinearModel  #: its injection-to-command part (margins)
    ppm_grad: np.ndarray | None = None  #: (rates, knobs)
    margin_grad: np.ndarray | None = None
    bandwidth_grad: np.ndarray | None = None
    torque_grad: np.ndarray | None = None


class AxisEvaluator:
    """One axis of ``design`` (its estimator ``kind``), the other axes at the design's loops:
    the sweep's plants linearized once; every candidate is then matrix algebra."""

    def __init__(self, design: Design, axis: int, kind: str, slacks):
        self.design, self.axis, self.kind = design, axis, kind
        self.analyzer = RateAnalyzer(design)
        self.rates = [float(r) for r in sweep_rates(design)]
        self.sweep = self.analyzer.sweep_model(axis, self.rates)
        self.inertia = self.analyzer.model.axes[axis].inertia
        self.margin_rate = design.rate_test.rate_min
        self.margin_plant = self.analyzer.open_loop(axis).plant_at(self.margin_rate)
        self._slacks = slacks  # (model, want_gradient) -> (margin, bandwidth, info): the tuning's
        self.hold_torque = holding_torque(self.analyzer, axis)

    def slacks(self, loop: LinearModel):
        """The margin and bandwidth slacks of a closed loop (and where each is least)."""
        return self._slacks(self.margin_loop(loop))

    def torque(self, loop: LinearModel) -> float:
        """Peak torque (N m) of a closed loop following the largest commanded acceleration."""
        return self._torque(loop)

    def margin_loop(self, loop: LinearModel) -> LinearModel:
        """The closed loop from the injection at the drive to the torque command."""
        n = AXIS_NAMES[self.axis]
        return loop.select([f"{n}_torque_injection"], [f"{n}_torque_command"])

    def evaluate(self, x: np.ndarray, gradient: bool = False) -> LoopValues:
        """The tuner's functions at log knobs ``x``. Raises :class:`MarginalModeError` when a
        loop is unstable."""
        controller = controller_at(self.design, self.axis, self.inertia, self.kind, x)
        loop = close_loop(self.margin_plant, controller, self.axis)
        check_stable(loop)
        siso = self.margin_loop(loop)
        margin, bandwidth, info = self._slacks(siso)
        if not gradient:
            return LoopValues(self.sweep.ppm(controller), margin, bandwidth, self._torque(loop), loop, siso)
        derivs = controller_derivatives(self.design, self.axis, self.inertia, self.kind, x)
        ppm, ppm_grad = self.sweep.ppm_and_gradient(controller, derivs)
        d_loops = [close_loop(self.margin_plant, dk, self.axis, derivative=True) for dk in derivs]
        margin_grad = np.array([_slack_derivative(loop, dl, info[0]) for dl in d_loops])
        bandwidth_grad = np.array([_slack_derivative(loop, dl, info[1]) for dl in d_loops])
        torque, torque_grad = self._torque_with_gradient(loop, d_loops)
        grads = (ppm_grad, margin_grad, bandwidth_grad, torque_grad)
        return LoopValues(ppm, margin, bandwidth, torque, loop, siso, *grads)

    # -- peak torque ------------------------------------------------------------------------------

    def _command(self, steps: int) -> np.ndarray:
        return parabolic_command(
            self.design.tuning.max_acceleration[self.axis], self.design.simulation.servo_period, steps
        )

    def _torque(self, loop: LinearModel) -> float:
        return peak_torque_of(loop, self.design.tuning.max_acceleration[self.axis], self.hold_torque)

    def _torque_with_gradient(self, loop: LinearModel, d_loops: Sequence[LinearModel]) -> tuple[float, np.ndarray]:
        """The peak torque and its derivative with respect to each knob. The peak's step ``k``
        comes from the simulation; there the torque is ``y_k = c' M^k z_0`` for the loop
        augmented with the command generator (a constant ``a T``, the rate, the angle), so its
        derivative is the reverse of that matrix power (as the interval statistic's)."""
        model = torque_model(loop)
        acceleration = self.design.tuning.max_acceleration[self.axis]
        period = loop.period
        steps = round(TORQUE_SECONDS / period)
        response = simulate_linear(model, parabolic_command(acceleration, period, steps))[:, 0]
        k = int(np.argmax(np.abs(response)))
        n = model.A.shape[0]
        m = np.zeros((n + 3, n + 3))
        m[:n, :n], m[:n, n + 1], m[:n, n + 2] = model.A, model.B[:, 1], model.B[:, 0]
        m[n, n] = 1.0  # a T, constant
        m[n + 1, n], m[n + 1, n + 1] = 1.0, 1.0  # rate += a T
        m[n + 2, n + 1], m[n + 2, n + 2] = period, 1.0  # angle += T rate
        row = np.r_[model.C[0], 0.0, model.D[0, 1], model.D[0, 0]]
        z0 = np.zeros(n + 3)
        z0[n] = acceleration * period
        _, trail = power_rows(row[None], m[None], np.array([k]))
        row_bar, m_bar = power_rows_reverse(z0[None], trail, (1, *m.shape))
        m_bar, row_bar = m_bar[0], row_bar[0]
        sign = np.sign(response[k])
        grads = []
        for d_loop in d_loops:
            dm = torque_model(d_loop)
            dy = (
                np.sum(m_bar[:n, :n] * dm.A)
                + m_bar[:n, n + 1] @ dm.B[:, 1]
                + m_bar[:n, n + 2] @ dm.B[:, 0]
                + row_bar[:n] @ dm.C[0]
                + row_bar[n + 1] * dm.D[0, 1]
                + row_bar[n + 2] * dm.D[0, 0]
            )
            grads.append(sign * dy)
        return float(abs(response[k])) + self.hold_torque, np.array(grads)


def _slack_derivative(loop: LinearModel, d_loop: LinearModel, info) -> float:
    """d(slack) for a derivative loop ``d_loop``, from the slack's sensitivity at its frequency
    ``w`` (:func:`ttdesign.analysis.margins.loop_slacks`): ``d piece = Re(kappa dL / L)``,
    ``L = -T / (1 + T)`` the loop gain of the closed loop ``T`` from the injection to the
    torque command, so ``dL / L = dT / (T (1 + T))`` with ``dT = xi dA y + dc y + xi db + dd``
    (``y = (zI - A)^-1 b``, ``xi = c (zI - A)^-1``)."""
    if info is None:
        return 0.0
    omega, sensitivity = info
    j, i = loop.input_index(f"{AXIS_NAMES[_axis_of(loop)]}_torque_injection"), 2  # row 2: torque command
    z = np.exp(1j * omega * loop.period)
    resolvent = z * np.eye(loop.A.shape[0]) - loop.A
    y = np.linalg.solve(resolvent, loop.B[:, j])
    xi = np.linalg.solve(resolvent.T, loop.C[i])
    t = loop.C[i] @ y + loop.D[i, j]
    dt = xi @ d_loop.A @ y + d_loop.C[i] @ y + xi @ d_loop.B[:, j] + d_loop.D[i, j]
    dlog = dt / (t * (1.0 + t))
    if sensitivity[0] == "smooth":
        return float(np.real(sensitivity[1] * dlog))
    _, k1, k2, s1, s2 = sensitivity
    d1, d2 = float(np.real(k1 * dlog)), float(np.real(k2 * dlog))
    return (d1 * s2 - d2 * s1) / (s2 - s1)


def _axis_of(loop: LinearModel) -> int:
    return AXIS_NAMES.index(loop.input_names[0].split("_")[0])
