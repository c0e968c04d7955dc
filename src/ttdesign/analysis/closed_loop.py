"""One axis's closed loop assembled by matrix algebra around its plant, linearized once.

The plant of an axis (sensor, drive, bearing, rings, the gimbals and the other two axes with
their own loops) does not depend on that axis's servo gains or Kalman gains, and its
controller (the estimator and the servo of Fig. 4, both linear) is known in closed form. So
the Diagram is linearized once per design, axis and operating point with the axis's
controller taken out (``build_table_diagram(..., open_axis=axis)``), and the closed loop for
any gains is the feedback interconnection of that plant with the controller's matrices:
exactly what linearizing the retuned Diagram gives (a test checks it to roundoff), at a few
microseconds instead of tens of milliseconds.

Signals (SI), as the analysis Diagram names them for the axis ``n``:

- plant inputs ``n_torque_command`` (the drive's command), ``n_sensor_noise``,
  ``n_torque_noise``, ``joint_torque[i]``; plant outputs ``n_measured_angle``,
  ``n_modelled_torque`` (what the controller reads), ``state[i]``, ``state[3+i]`` (angle and
  rate), ``n_axis_torque``;
- controller inputs: measured angle, modelled torque, ``n_commanded_angle``,
  ``n_commanded_rate``, ``n_torque_feedforward``; output the torque command;
- closed loop: the inputs of the analysis Diagram for this axis (the commands, the noises,
  the feedforward, the gravity torque and the loop-break ``n_torque_injection`` added to the
  drive's command), the outputs angle, rate, torque command and axis torque.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ttdesign.analysis.linearize import Linearizer, LinearModel, MarginalModeError, reduced
from ttdesign.models.diagram import AXIS_NAMES, build_table_diagram
from ttdesign.models.params import TableModel
from ttdesign.models.systems.estimator import AxisEstimator, EstimatorParams
from ttdesign.models.systems.servo import AxisServo, ServoParams

__all__ = [
    "Controller",
    "OpenLoop",
    "check_stable",
    "close_loop",
    "close_loops",
    "closed_loop_names",
    "controller_matrices",
    "with_filter",
]


@dataclasses.dataclass(frozen=True)
class Controller:
    """One axis's estimator and servo as one discrete linear system (Fig. 4):
    ``x+ = A x + B w``, ``torque_command = C x + D w`` with ``x = [estimate, integral,
    compensation]`` and ``w = [measured_angle, modelled_torque, commanded_angle,
    commanded_rate, torque_feedforward]`` (SI). Entries may be complex (complex-step
    derivatives)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def controller_matrices(servo: ServoParams, estimator: EstimatorParams) -> Controller:
    """The controller of :class:`Controller` from the coefficients of the estimator's and the
    servo's ``LinearSystem`` primitives (the very matrices the Diagram holds), interconnected
    as :func:`ttdesign.models.diagram.build_axis_servo` wires them.

    Parameters
    ----------
    servo : ServoParams
        The servo's parameters.
    estimator : EstimatorParams
        The estimator's parameters.

    Returns
    -------
    Controller
        The controller.
    """
    (la, lb, lc, ld), (ha, hb, _, _) = AxisServo.coefficients(servo)
    ea, eb, ec, ed = AxisEstimator.coefficients(estimator)
    ne = ea.shape[0]
    nk = ne + 2  # estimate, rate-error integral, held compensation
    dtype = np.result_type(la, lb, lc, ld, ha, hb, ea, eb, ec, ed)
    # Every signal as a row over s = [x_k (nk); w (5)].
    width = nk + 5
    x_e = np.zeros((ne, width), dtype)
    x_e[:, :ne] = np.eye(ne)
    integral = np.zeros((1, width), dtype)
    integral[0, ne] = 1.0
    held = np.zeros((1, width), dtype)
    held[0, ne + 1] = 1.0
    w = np.zeros((5, width), dtype)
    w[:, nk:] = np.eye(5)
    y, u, cmd_angle, cmd_rate, ff = (w[i : i + 1] for i in range(5))
    estimator_in = np.vstack([y, u, held])  # measured angle, applied torque, compensation
    estimates = ec @ x_e + ed @ estimator_in
    servo_in = np.vstack([cmd_angle, cmd_rate, estimates, ff])
    torque = lc @ integral + ld @ servo_in
    nxt = np.vstack(
        [
            ea @ x_e + eb @ estimator_in,
            la @ integral + lb @ servo_in,
            ha @ held + hb @ np.vstack([torque, servo_in]),
        ]
    )
    return Controller(nxt[:, :nk], nxt[:, nk:], torque[:, :nk], torque[:, nk:])


def with_filter(controller: Controller, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> Controller:
    """``controller`` with a filter whose output adds to its torque command (SI): ``f+ = a f +
    b [measured_angle, commanded_angle]``, added torque ``c f`` (no direct term: the servo's
    one-period computation delay is kept). The filter reads two of the controller's inputs and
    nothing of its state, so the result is block triangular: ``[x; f]``.

    Parameters
    ----------
    controller : Controller
        The estimator and servo.
    a : np.ndarray
        The filter's state matrix (nf, nf).
    b : np.ndarray
        Its input matrix (nf, 2): measured angle, commanded angle.
    c : np.ndarray
        Its output row (nf,), torque (N m) per state.

    Returns
    -------
    Controller
        The controller with the filter, state ``[x; f]``.
    """
    ak, bk, ck, dk = controller.A, controller.B, controller.C, controller.D
    n, nf = ak.shape[0], a.shape[0]
    dtype = np.result_type(ak, a, b, c)
    big_a = np.zeros((n + nf, n + nf), dtype)
    big_a[:n, :n], big_a[n:, n:] = ak, a
    big_b = np.zeros((n + nf, bk.shape[1]), dtype)
    big_b[:n] = bk
    big_b[n:, 0], big_b[n:, 2] = b[:, 0], b[:, 1]  # measured angle, commanded angle
    return Controller(big_a, big_b, np.hstack([ck, np.reshape(c, (1, nf))]), dk)


def closed_loop_names(axis: int, measurements: bool = False) -> tuple[list[str], list[str]]:
    """Input and output names of :func:`close_loop`'s model for ``axis`` (with
    ``measurements``, the controller's two measurements appended to the outputs).

    Parameters
    ----------
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    measurements : bool
        Append the measured angle and the modelled torque to the outputs.

    Returns
    -------
    tuple[list[str], list[str]]
        Input names and output names.
    """
    n = AXIS_NAMES[axis]
    inputs = [
        f"{n}_commanded_angle",
        f"{n}_commanded_rate",
        f"{n}_torque_feedforward",
        f"{n}_sensor_noise",
        f"{n}_torque_noise",
        f"joint_torque[{axis}]",
        f"{n}_torque_injection",
    ]
    outputs = [f"state[{axis}]", f"state[{3 + axis}]", f"{n}_torque_command", f"{n}_axis_torque"]
    if measurements:
        outputs += [f"{n}_measured_angle", f"{n}_modelled_torque"]
    return inputs, outputs


def close_loop(
    plant: LinearModel, controller: Controller, axis: int, derivative: bool = False, measurements: bool = False
) -> LinearModel:
    """The closed loop of ``plant`` (:class:`OpenLoop`'s model: inputs torque command, sensor
    noise, torque noise, gravity torque; outputs measured angle, modelled torque, angle,
    rate, axis torque) and ``controller``. The plant has no feedthrough from the command
    (the drive holds its torque), so there is no algebraic loop:

        u = C_k x_k + D_ky y + D_kr r,    y = C_y x + D_ye e,   drive command = u + injection

    The loop's matrices are linear in the controller's: with ``derivative``, ``controller``
    holds derivatives of the controller's matrices and the result the loop's derivatives (the
    plant's own terms, which do not change, left out). ``measurements``: the outputs also
    carry the measured angle and the modelled torque (what the controller reads).

    Parameters
    ----------
    plant : LinearModel
        The reduced plant.
    controller : Controller
        The controller (or, with ``derivative``, its matrices' derivatives).
    axis : int
        Axis index (0 outer, 1 middle, 2 inner).
    derivative : bool
        Whether ``controller`` holds derivatives.
    measurements : bool
        Also output the controller's two measurements.

    Returns
    -------
    LinearModel
        The closed loop (or its derivative).
    """
    stack = (plant.A[None], plant.B[None], plant.C[None], plant.D[None])
    matrices = close_loops(*stack, controller, derivative, measurements)
    inputs, outputs = closed_loop_names(axis, measurements)
    return LinearModel(*(m[0] for m in matrices), plant.period, inputs, outputs)


def close_loops(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    d: np.ndarray,
    controller: Controller,
    derivative: bool = False,
    measurements: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`close_loop` for a stack of plants of one size (``a`` (R, n, n), ``b``, ``c``,
    ``d``): the stacked closed-loop ``(A, B, C, D)``.

    Parameters
    ----------
    a : np.ndarray
        Plants' A, shape (R, n, n).
    b : np.ndarray
        Plants' B.
    c : np.ndarray
        Plants' C.
    d : np.ndarray
        Plants' D.
    controller : Controller
        The controller (or, with ``derivative``, its matrices' derivatives).
    derivative : bool
        Whether ``controller`` holds derivatives.
    measurements : bool
        Also output the controller's two measurements.

    Returns
    -------
    tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
        The stacked closed-loop A, B, C, D.
    """
    own = 0.0 if derivative else 1.0  # the plant's own terms: absent from a derivative
    b_u, b_e = b[:, :, :1], b[:, :, 1:]  # command; sensor noise, torque noise, gravity
    c_y, d_ye = c[:, :2], d[:, :2, 1:]  # measured angle, modelled torque
    c_z, d_ze = c[:, 2:], d[:, 2:, 1:]  # angle, rate, axis torque
    ak, bk, ck, dk = controller.A, controller.B, controller.C, controller.D
    bk_y, bk_r = bk[:, :2], bk[:, 2:]
    dk_y, dk_r = dk[:, :2], dk[:, 2:]
    r, n, nk = a.shape[0], a.shape[1], ak.shape[0]
    dtype = np.result_type(a, ak)
    dky_cy = dk_y @ c_y  # (R, 1, n)
    a_cl = np.zeros((r, n + nk, n + nk), dtype)
    a_cl[:, :n, :n] = own * a + b_u @ dky_cy
    a_cl[:, :n, n:] = b_u @ ck
    a_cl[:, n:, :n] = bk_y @ c_y
    a_cl[:, n:, n:] = ak
    # inputs: commands and feedforward (r, 3), noises and gravity (e, 3), injection (1)
    b_cl = np.zeros((r, n + nk, 7), dtype)
    b_cl[:, :n, :3] = b_u @ dk_r
    b_cl[:, n:, :3] = bk_r
    b_cl[:, :n, 3:6] = own * b_e + b_u @ (dk_y @ d_ye)
    b_cl[:, n:, 3:6] = bk_y @ d_ye
    b_cl[:, :n, 6:] = own * b_u
    # outputs: angle, rate, torque command, axis torque
    c_cl = np.zeros((r, 4, n + nk), dtype)
    c_cl[:, :2, :n] = own * c_z[:, :2]
    c_cl[:, 2, :n] = dky_cy[:, 0]
    c_cl[:, 2, n:] = ck[0]
    c_cl[:, 3, :n] = own * c_z[:, 2]
    d_cl = np.zeros((r, 4, 7), dtype)
    d_cl[:, :2, 3:6] = own * d_ze[:, :2]
    d_cl[:, 2, :3] = dk_r[0]
    d_cl[:, 2, 3:6] = (dk_y @ d_ye)[:, 0]
    d_cl[:, 3, 3:6] = own * d_ze[:, 2]
    if measurements:  # measured angle, modelled torque: the plant's, no term from the command
        c_cl = np.concatenate([c_cl, np.concatenate([own * c_y, np.zeros((r, 2, nk), dtype)], axis=2)], axis=1)
        d_meas = np.zeros((r, 2, 7), dtype)
        d_meas[:, :, 3:6] = own * d_ye
        d_cl = np.concatenate([d_cl, d_meas], axis=1)
    return a_cl, b_cl, c_cl, d_cl


def check_stable(model: LinearModel, margin: float = 1e-9) -> None:
    """Raise :class:`MarginalModeError` if ``model`` (a reduced closed loop: every mode left is
    reached by its inputs) has a mode on or outside the unit circle.

    Parameters
    ----------
    model : LinearModel
        The reduced closed loop.
    margin : float
        How far inside the unit circle every mode must be.
    """
    radius = model.spectral_radius()
    if radius >= 1.0 - margin:
        raise MarginalModeError(
            f"the loop has a mode with |lambda| = {radius:.9f} (on or outside the unit circle):"
            " the servo is unstable at this operating point"
        )


class OpenLoop:
    """The plant of one axis with its controller taken out, linearized at each operating point
    once (the axis turning at a rate, rad/s, the others holding the rate-test attitude with
    their own loops) and reduced to what the axis's loop sees
    (:func:`ttdesign.analysis.linearize.reduced`)."""

    def __init__(self, model: TableModel, axis: int, rates: Sequence[float] = ()):
        self.model = model
        self.axis = axis
        table = build_table_diagram(model, mode="analysis", open_axis=axis)
        self.linearizer = Linearizer(table)
        self._plants: dict[float, LinearModel] = {}
        n = AXIS_NAMES[axis]
        self.inputs = [f"{n}_torque_command", f"{n}_sensor_noise", f"{n}_torque_noise", f"joint_torque[{axis}]"]
        self.outputs = [
            f"{n}_measured_angle",
            f"{n}_modelled_torque",
            f"state[{axis}]",
            f"state[{3 + axis}]",
            f"{n}_axis_torque",
        ]
        for rate in rates:
            self.plant_at(rate)

    def plant_at(self, rate: float) -> LinearModel:
        """The reduced plant with the axis at ``rate`` (rad/s), linearized on first use.

        Parameters
        ----------
        rate : float
            Rate (rad/s).

        Returns
        -------
        LinearModel
            The reduced plant.
        """
        rate = float(rate)
        if rate not in self._plants:
            speeds = [0.0, 0.0, 0.0]
            speeds[self.axis] = rate
            full = self.linearizer.at(list(self.model.design.rate_test.hold_angles), speeds)
            self._plants[rate] = reduced(full.select(self.inputs, self.outputs))
        return self._plants[rate]

    def retune(self, model: TableModel) -> None:
        """The other axes' loops of ``model`` (same design otherwise): the Diagram's
        coefficients replaced in place and every plant linearized again on use.

        Parameters
        ----------
        model : TableModel
            The table model with the new loops.
        """
        self.linearizer.retune(model)
        self.model = model
        self._plants.clear()

    def closed(self, controller: Controller, rates: Sequence[float]) -> list[LinearModel]:
        """The closed loop at each of ``rates`` for ``controller``.

        Parameters
        ----------
        controller : Controller
            The controller.
        rates : Sequence[float]
            Rates (rad/s).

        Returns
        -------
        list[LinearModel]
            One closed loop per rate.
        """
        return [close_loop(self.plant_at(r), controller, self.axis) for r in rates]
