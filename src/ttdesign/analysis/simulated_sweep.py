"""Fig. 6 by simulation: the nonlinear Diagram at every operating point, checkpointed and
distributed, against the closed form, with the closed form's linear loop as control variate.

A *point* is one axis at one commanded rate (the others hold the rate-test attitude). Its
statistic is the closed form's: the rate stability over the interval theta0 (1 deg),
``sqrt(E[(e(t + T) - e(t))^2]) / theta0`` with ``T = theta0 / rate`` and ``e`` the angle
error against the exact ramp, T interpolated between the neighbouring servo periods as the
closed form interpolates ``R(T)``.

How it is estimated (:mod:`ttdesign.analysis.control_variate`). Each run steps, beside the
nonlinear Diagram, the closed form's linear loop at the point on the same noise samples and
the same angle (common random numbers), started in its stationary state; the exact
expectation of the linear statistic is known in closed form, so the nonlinear mean square is
estimated as that value plus the mean of the paired differences of the two statistics, which
carry only the nonlinearity's variance. Where the linear loop is unstable (no closed form)
the plain estimator remains: the linear stream is zero.

How long (:func:`plan_sweep`, :func:`run_ticks`). The angle error decorrelates over the
slowest time constant tau of the closed position loop; the statistics are kept in blocks of a
few tau, the batches of the interval (which samples and how batched:
:class:`~ttdesign.analysis.control_variate.Sampling`). A point is ``runs`` runs (each its own
noise stream, started at angles evenly spread over one revolution of the moving axis); each
first settles for a warm-up (16 tau, at least 2 s) from the steady operating point, fills its
delay line (T) and runs a pilot of ``PILOT_BLOCKS`` blocks over the runs. From the pilots'
blocks every run's length is then set (:func:`run_ticks`) for a relative standard error
``precision`` of the rms: the variance of the differences, not of the statistic, sets it, so
a point where the Diagram is nearly linear needs little more than its pilot and the minimum of
batches, and one where the nonlinearity dominates as long as the plain estimator would. The
estimate comes from the blocks after the pilot.

How it runs (:func:`run_sweep`). A run is cut into segments of at most ``segment_ticks``
servo periods (and at the end of its pilot); a segment is one task (:func:`run_segment`) that
starts from the previous segment's checkpoint (the Diagram's discrete state, the time, the
linear loop's state, the two delay lines and the running sums) and returns the next one.
Tasks go to a local process pool or a Dask cluster; the caller's ``store`` keeps the
checkpoints, so an interrupted sweep resumes where it stopped. The noise is a pure function of
(seed, stream, tick), a segment always starts from a stored checkpoint and a run's length is a
pure function of its point's pilot blocks, which every later checkpoint carries, so the result
is the same whatever the scheduling, the worker count or the interruptions.

Which points disagree and why (:class:`PointResult`). A point agrees when the linear loop's
exact value is inside the simulated 95% interval (both in mean squares) or the two rms values
are within the relative precision asked of each other. For each nonlinear
element the runs accumulate what the linear model does not have: the bearing's drag and the
rings' friction deviations from their steady sliding values (hysteresis, stick-slip) and the
sensor's quantization (``q^2 / 12``); each is turned into ppm with the closed form's
sensitivity to white torque (phi2) or sensor (phi3) noise of that variance, and the largest
names the dominant cause of a disagreement.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import math
import multiprocessing
import queue
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from ttdesign.analysis.control_variate import (
    LinearSurrogate,
    Sampling,
    build_surrogate,
    cv_estimate,
    interval_blocks,
    interval_lag,
    run_blocks,
)
from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.parallel import DEFAULT_TIMEOUT, available_cpus, scheduler_lost, worker_threads
from ttdesign.analysis.rate_stability import RateAnalyzer, check_rate
from ttdesign.analysis.simulate import make_simulator, rate_commands, run_chunks
from ttdesign.design import Design, units
from ttdesign.models.diagram import set_operating_point
from ttdesign.models.fast_diagram import noise_params, simulation_table
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.params import rate_command, table_model
from ttdesign.models.systems.servo import ServoParams, closed_loop_polynomial
from ttdesign.models.systems.transmission import steady_friction

__all__ = [
    "CAUSES",
    "CHECKPOINT_LAYOUT",
    "RUNS",
    "SEGMENT_TICKS",
    "Checkpoint",
    "PointPlan",
    "PILOT_BLOCKS",
    "PointResult",
    "SegmentTask",
    "Store",
    "SweepSpec",
    "plan_sweep",
    "point_result",
    "run_segment",
    "run_sweep",
    "run_ticks",
]

#: Independent runs per point (their start angles evenly spread over a revolution). One: the
#: control variate takes the linear part's dependence on the start angle exactly, and at the
#: low rates a run's delay line (1000 s at 0.001 deg/s) is what a point costs.
RUNS = 1
#: Servo periods per segment at most (1024 s at the default period).
SEGMENT_TICKS = 2**20
#: The nonlinear causes a disagreement is put down to.
CAUSES = ("hysteresis", "stick-slip", "quantization")
#: Running sums of a run's statistics stream, in order.
SUMS = ("error_sq", "rate_error_sq", "samples", "bearing_dev_sq", "ring_dev_sq")
#: What a checkpoint holds (a checkpoint folder of another layout is not resumed).
CHECKPOINT_LAYOUT = (
    "control variate: tick, Diagram state, linear loop state, delay lines (nonlinear, linear), "
    "sums (error, rate error, samples, bearing, rings), blocks (difference, nonlinear, linear)"
)
#: Blocks of every point's pilot, over its runs (their variance sets the runs' length).
PILOT_BLOCKS = 4
#: Slowest time constants of warm-up (at least 2 s): the start's transient is then below 1e-6.
WARMUP_TAU = 16.0


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What to simulate: ``axes`` (0 outer, 1 middle, 2 inner), ``rates`` (rad/s), the relative
    ``precision`` (standard error) of the interval statistic, the ``seed`` of every noise
    stream, the ``runs`` per point and the ``segment_ticks`` (servo periods) per segment."""

    axes: tuple[int, ...]
    rates: tuple[float, ...]
    precision: float
    seed: int
    runs: int = RUNS
    segment_ticks: int = SEGMENT_TICKS

    def key(self) -> dict[str, Any]:
        """The spec as plain data (for a checkpoint folder's marker).

        Returns
        -------
        dict[str, Any]
            The spec's fields (SI, units in the names).
        """
        return {
            "axes": list(self.axes),
            "rates_rad_per_s": [float(r) for r in self.rates],
            "precision": float(self.precision),
            "seed": int(self.seed),
            "runs": int(self.runs),
            "segment_ticks": int(self.segment_ticks),
        }


@dataclasses.dataclass(frozen=True)
class PointPlan:
    """One operating point's simulation plan and the closed-form numbers it is judged by (SI).

    ``rate`` is the commanded rate (``requested`` quantized as the command system does, a few
    parts in 10^5 at the lowest rate); ``sampling`` holds the interval in servo periods and
    which interval samples the statistic uses in blocks. A run is ``warmup`` periods of
    settling, ``lag + 1`` to fill the delay line, then blocks: ``pilot_blocks`` of pilot, then
    as many as :func:`run_ticks` sets. ``width`` (3 tau) is how long the angle error stays
    correlated, in periods."""

    index: int
    axis: int
    requested: float  #: the rate asked for (rad/s): the closed form's operating point
    rate: float
    period: float
    interval: float  #: theta0 (rad)
    sampling: Sampling
    warmup: int
    width: int
    pilot_blocks: int
    precision: float
    segment_ticks: int
    closed_form_ppm: float  #: nan where the linear loop is unstable
    torque_sensitivity: float  #: interval variance per unit variance of white torque noise (rad^2 / (N m)^2)
    sensor_sensitivity: float  #: the same for white sensor noise (rad^2 / rad^2)
    quantization_step: float  #: the moving axis's sensor count (rad; 0: none)
    steady_bearing: float  #: the bearing's steady drag at the rate (N m)
    steady_rings: float  #: the rings' steady friction at the rate (N m)
    start: float  #: the moving axis's angle at the start of run 0 (rad)
    surrogate: LinearSurrogate | None  #: the control variate (None where the linear loop is unstable)

    @property
    def axis_name(self) -> str:
        return AXIS_NAMES[self.axis]

    @property
    def linear_mean_square(self) -> float:
        """The linear loop's exact interval mean square (rad^2; 0 without one)."""
        return self.surrogate.mean_square if self.surrogate is not None else 0.0

    @property
    def lag(self) -> int:
        """The interval's whole servo periods."""
        return self.sampling.lag

    def end_tick(self, blocks: int) -> int:
        """The last tick of a run of ``blocks`` blocks of statistics.

        Parameters
        ----------
        blocks : int
            Number of blocks.

        Returns
        -------
        int
            The tick.
        """
        return self.warmup + self.lag + 2 + self.sampling.last_sample(blocks)

    @property
    def pilot_end(self) -> int:
        return self.end_tick(self.pilot_blocks)

    def segments(self, end: int | None = None) -> list[tuple[int, int]]:
        """Tick ranges ``[first, last)`` of the segments of a run ending at ``end`` (default:
        its pilot): the warm-up, then the statistics cut at ``segment_ticks`` and at the end of
        the pilot. A longer run's segments begin with the pilot's.

        Parameters
        ----------
        end : int | None
            The run's last tick; None for its pilot's.

        Returns
        -------
        list[tuple[int, int]]
            The ranges.
        """
        out = [(0, self.warmup)]
        for first, stop in ((self.warmup, self.pilot_end), (self.pilot_end, end or self.pilot_end)):
            while first < stop:
                out.append((first, min(first + self.segment_ticks, stop)))
                first = out[-1][1]
        return out

    def stream(self, run: int) -> int:
        """The noise stream of ``run``: a stable 63-bit number of (axis, rate, run).

        Parameters
        ----------
        run : int
            Run index.

        Returns
        -------
        int
            The stream.
        """
        text = f"{self.axis}:{self.rate!r}:{run}".encode()
        return int.from_bytes(hashlib.sha256(text).digest()[:8], "little") >> 1


@dataclasses.dataclass
class Checkpoint:
    """The state of a run at ``tick``: the Diagram's discrete state, the linear loop's state at
    the next tick, the last ``lag + 1`` angle errors of both (the delay lines, shape (2, n)),
    the running sums ``SUMS`` and the block sums of the interval statistics (blocks x 3)."""

    tick: int
    state: np.ndarray
    surrogate: np.ndarray
    tail: np.ndarray
    sums: np.ndarray
    blocks: np.ndarray

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The checkpoint as named arrays (for ``numpy.savez``).

        Returns
        -------
        dict[str, np.ndarray]
            The arrays by field name.
        """
        fields = ("state", "surrogate", "tail", "sums", "blocks")
        return {"tick": np.array(self.tick), **{k: getattr(self, k) for k in fields}}

    @classmethod
    def from_arrays(cls, data) -> Checkpoint:
        """The checkpoint of :meth:`to_arrays`'s arrays.

        Parameters
        ----------
        data : Mapping[str, numpy.ndarray]
            The arrays by field name (a loaded ``.npz``).

        Returns
        -------
        Checkpoint
            The checkpoint.
        """
        fields = ("state", "surrogate", "tail", "sums", "blocks")
        return cls(int(data["tick"]), *(np.array(data[k]) for k in fields))


@dataclasses.dataclass(frozen=True)
class SegmentTask:
    """Segment ``segment`` (ticks ``span``) of run ``run`` of a point, from ``checkpoint``
    (None: the start)."""

    design: Design
    plan: PointPlan
    runs: int
    run: int
    segment: int
    span: tuple[int, int]
    seed: int
    checkpoint: Checkpoint | None


class Store(Protocol):
    """Where the checkpoints live (the caller's; the sweep itself writes no file)."""

    def latest(self, point: int, run: int) -> tuple[int, Checkpoint] | None:
        """The last completed segment of a run and its checkpoint, or None.

        Parameters
        ----------
        point : int
            Point index.
        run : int
            Run index.

        Returns
        -------
        tuple[int, Checkpoint] | None
            Segment index and checkpoint, or None.
        """

    def save(self, point: int, run: int, segment: int, checkpoint: Checkpoint) -> None:
        """Keep ``checkpoint`` as the state after ``segment``.

        Parameters
        ----------
        point : int
            Point index.
        run : int
            Run index.
        segment : int
            Segment index.
        checkpoint : Checkpoint
            The state after it.
        """


# -- planning ------------------------------------------------------------------------------------


def _slowest_time_constant(servo: ServoParams) -> float:
    """The slowest time constant (s) of the axis's closed position loop (its characteristic
    polynomial with the estimator exact): how long the angle error stays correlated."""
    roots = np.roots(closed_loop_polynomial(servo))
    return 1.0 / float(np.min(np.abs(roots.real)))


def _sensitivities(analyzer: RateAnalyzer, axis: int, rate: float) -> tuple[float, float, float]:
    """The closed form's interval ppm, and its interval variance per unit variance of white
    torque (phi2) and sensor (phi3) noise at the point."""
    try:
        result = analyzer.analyze(axis, rate)
    except MarginalModeError:  # the linear loop is unstable here (slip rings below their Stribeck velocity)
        return math.nan, math.nan, math.nan
    sens = {"phi2": math.nan, "phi3": math.nan}
    for c in result.contributions:
        if c.source.name in sens and c.source.rms > 0:
            sens[c.source.name] = c.interval_variance / c.source.rms**2
    return result.interval_ppm, sens["phi2"], sens["phi3"]


def _surrogate(analyzer: RateAnalyzer, axis: int, rate: float, interval: float) -> LinearSurrogate | None:
    try:
        return build_surrogate(analyzer, axis, rate, interval)
    except MarginalModeError:
        return None


def plan_sweep(design: Design, spec: SweepSpec) -> list[PointPlan]:
    """Every point's plan (axes outer to inner, rates as given), see the module docstring.

    Parameters
    ----------
    design : Design
        The design.
    spec : SweepSpec
        The sweep.

    Returns
    -------
    list[PointPlan]
        One plan per point.
    """
    if not 0.0 < spec.precision <= 0.5:
        raise ValueError(f"precision must be > 0 and <= 0.5, got {spec.precision!r}")
    if spec.runs < 1:
        raise ValueError(f"runs must be at least 1, got {spec.runs!r}")
    analyzer = RateAnalyzer(design)
    model = analyzer.model
    period = design.simulation.servo_period
    theta0 = design.rate_test.interval
    plans = []
    for axis in spec.axes:
        tau = _slowest_time_constant(model.axes[axis].servo)
        width = math.ceil(3.0 * tau / period)
        warmup = max(math.ceil(WARMUP_TAU * tau / period), math.ceil(2.0 / period))
        ax = model.axes[axis]
        for requested in spec.rates:
            check_rate(design, requested)
            rate = rate_command(design, requested).rate
            lag, weight = interval_lag(theta0, rate, period)
            cf, torque, sensor = _sensitivities(analyzer, axis, requested)
            plans.append(
                PointPlan(
                    index=len(plans),
                    axis=axis,
                    requested=float(requested),
                    rate=rate,
                    period=period,
                    interval=theta0,
                    sampling=Sampling.of(lag, weight, width),
                    warmup=warmup,
                    width=width,
                    pilot_blocks=math.ceil(PILOT_BLOCKS / spec.runs),
                    precision=spec.precision,
                    segment_ticks=spec.segment_ticks,
                    closed_form_ppm=cf,
                    torque_sensitivity=torque,
                    sensor_sensitivity=sensor,
                    quantization_step=float(ax.sensor.resolution),
                    steady_bearing=ax.bearing.steady_drag(rate),
                    steady_rings=float(steady_friction(rate, ax.rings)),
                    start=float(design.rate_test.hold_angles[axis]),
                    surrogate=_surrogate(analyzer, axis, rate, theta0) if math.isfinite(cf) else None,
                )
            )
    return plans


def run_ticks(plan: PointPlan, pilots: Sequence[Checkpoint]) -> int:
    """The last tick of every run of ``plan``, from its runs' checkpoints at or after the end
    of their pilots (:func:`~ttdesign.analysis.control_variate.run_blocks` on the pilot's
    blocks, which later checkpoints keep unchanged).

    Parameters
    ----------
    plan : PointPlan
        The point's plan.
    pilots : Sequence[Checkpoint]
        Each run's checkpoint at or after its pilot.

    Returns
    -------
    int
        The tick.
    """
    pilot = np.array([c.blocks[: plan.pilot_blocks] for c in pilots])
    blocks = run_blocks(pilot, plan.linear_mean_square, plan.precision, plan.sampling)
    return plan.end_tick(blocks)


# -- one segment ---------------------------------------------------------------------------------

LOGGED = ("bearing_torque", "ring_torque")


def _discrete_state(context) -> np.ndarray:
    """Every discrete state group of ``context``, concatenated."""
    values = context.get_discrete_state()
    return np.concatenate([values.get_vector(g).CopyToVector() for g in range(values.num_groups())])


def _set_discrete_state(context, state: np.ndarray) -> None:
    values = context.get_mutable_discrete_state()
    offset = 0
    for g in range(values.num_groups()):
        group = values.get_mutable_vector(g)
        group.SetFromVector(state[offset : offset + group.size()])
        offset += group.size()
    if offset != state.size:
        raise ValueError(f"a checkpoint of {state.size} state values for a Diagram of {offset}")


def _run_setup(task: SegmentTask):
    """The run's fast Diagram, its simulator and its command, at the task's starting state."""
    plan, design = task.plan, task.design
    start = list(design.rate_test.hold_angles)
    start[plan.axis] = plan.start + 2.0 * math.pi * task.run / task.runs
    rates = [0.0, 0.0, 0.0]
    rates[plan.axis] = plan.rate
    commands = rate_commands(design, rates, start)
    table = simulation_table(table_model(design), commands, seed=task.seed, logged=LOGGED, stream=plan.stream(task.run))
    simulator = make_simulator(table)
    context = simulator.get_mutable_context()
    if task.checkpoint is None:
        set_operating_point(table, context, [c.start for c in commands], [c.rate for c in commands])
    else:
        context.SetTime(task.checkpoint.tick * plan.period)
        _set_discrete_state(context, task.checkpoint.state)
    simulator.Initialize()
    return table, simulator, commands[plan.axis]


class _Run:
    """A run's statistics between two checkpoints: the linear loop stepped in lockstep with
    the Diagram, the delay lines, the sums and the blocks."""

    def __init__(self, task: SegmentTask, table, command):
        plan, checkpoint = task.plan, task.checkpoint
        self.plan, self.command = plan, command
        self.noise = noise_params(table.model, task.seed, plan.stream(task.run))
        self.surrogate = plan.surrogate
        self.stepper = self.surrogate.stepper() if self.surrogate is not None else None
        if checkpoint is None:
            self.next = 1  # the tick the linear loop's state is at
            self.x = self.surrogate.start(command.start, self.noise) if self.surrogate is not None else np.zeros(0)
            self.tail, self.sums, self.blocks = np.zeros((2, 0)), np.zeros(len(SUMS)), np.zeros((0, 3))
        else:
            self.next = checkpoint.tick + 1
            self.x, self.tail = checkpoint.surrogate, checkpoint.tail
            self.sums, self.blocks = checkpoint.sums.copy(), checkpoint.blocks.copy()

    def push(self, time: np.ndarray, signals: dict[str, np.ndarray], statistics: bool) -> None:
        """One chunk of the Diagram's logged samples (the ticks after the last one pushed)."""
        plan, command, axis = self.plan, self.command, self.plan.axis
        first = round(time[0] / plan.period)
        if first != self.next:
            raise ValueError(f"samples from tick {first}, the linear loop is at tick {self.next}")
        error = signals["state"][:, axis] - (command.start + command.rate * time)
        if self.surrogate is not None:
            linear, self.x = self.surrogate.advance(self.stepper, self.x, first, time.size, command.start, self.noise)
        else:
            linear = np.zeros(time.size)
        self.next = first + time.size
        if not statistics:
            return
        seen = first - (plan.warmup + 1)
        self.tail, self.blocks = interval_blocks(
            plan.sampling, self.tail, np.vstack([error, linear]), seen, self.blocks
        )
        velocity = signals["state"][:, 3 + axis] - command.rate
        bearing = signals["bearing_torque"][:, axis] - plan.steady_bearing
        rings = signals["ring_torque"][:, axis] - plan.steady_rings
        self.sums += [error @ error, velocity @ velocity, error.size, bearing @ bearing, rings @ rings]


def run_segment(task: SegmentTask) -> Checkpoint:
    """Simulate one segment of a run from its checkpoint and return the next checkpoint.

    Parameters
    ----------
    task : SegmentTask
        The plan, the segment's tick range and the checkpoint at its start.

    Returns
    -------
    Checkpoint
        The checkpoint at its end.
    """
    plan = task.plan
    first, last = task.span
    if (task.checkpoint.tick if task.checkpoint is not None else 0) != first:
        raise ValueError(f"segment {task.segment} starts at tick {first}, the checkpoint is at another tick")
    table, simulator, command = _run_setup(task)
    run = _Run(task, table, command)
    start_time = first * plan.period
    for time, signals in run_chunks(table, simulator, (last - first) * plan.period, chunk=4.0):
        keep = time > start_time  # the sample at the start was the previous segment's last
        if keep.any():
            run.push(time[keep], {k: v[keep] for k, v in signals.items()}, task.segment > 0)
    state = _discrete_state(simulator.get_context())
    return Checkpoint(last, state, run.x, np.asarray(run.tail, dtype=float), run.sums, run.blocks)


# -- results -------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class PointResult:
    """A point's simulated interval statistic (ppm) with its 95% half-width, the linear loop's
    exact value it is judged by, whether they agree, the variance ratio (how many times the
    simulated statistics the plain estimator would have needed for the same interval) and each
    nonlinear cause's share in ppm (see the module docstring)."""

    plan: PointPlan
    simulated_ppm: float
    ci95_ppm: float
    runs: int
    simulated_seconds: float
    causes_ppm: dict[str, float]
    #: rms deviations from the linear model: bearing and ring torques (N m), quantization (rad)
    deviations: dict[str, float] = dataclasses.field(default_factory=dict)
    mean_square: float = math.nan  #: the estimate (rad^2)
    half_width: float = math.nan  #: its 95% half-width (rad^2)
    variance_ratio: float = math.nan
    batches: int = 0

    @property
    def linear_ppm(self) -> float:
        """The linear loop's exact value of the simulated statistic (nan: no closed form)."""
        if self.plan.surrogate is None:
            return math.nan
        return units.ppm(math.sqrt(self.plan.linear_mean_square) / self.plan.interval)

    @property
    def agrees(self) -> bool:
        """The linear loop's exact mean square inside the simulated 95% interval, or the two
        rms values within the relative precision asked of each other: the control variate's
        interval is often 10^-5 wide, and a nonlinearity below the precision asked is not what
        the sweep looks for (never where the linear loop is unstable: it has no value there)."""
        if self.plan.surrogate is None:
            return False
        linear = self.plan.linear_mean_square
        if abs(self.mean_square - linear) <= self.half_width:
            return True
        return abs(math.sqrt(max(self.mean_square, 0.0)) - math.sqrt(linear)) <= self.plan.precision * math.sqrt(linear)

    @property
    def cause(self) -> str:
        """The dominant nonlinear cause of a disagreement ('' when the two agree). Where the
        linear loop is unstable (no sensitivities) the larger torque deviation names it."""
        if self.agrees:
            return ""
        finite = {k: v for k, v in self.causes_ppm.items() if math.isfinite(v)}
        if finite:
            return max(finite, key=finite.get)
        torques = {k: self.deviations.get(k, math.nan) for k in ("hysteresis", "stick-slip")}
        torques = {k: v for k, v in torques.items() if math.isfinite(v)}
        return max(torques, key=torques.get) if torques else "unknown"


def _to_ppm(mean_square: float, half_width: float, interval: float) -> tuple[float, float]:
    """The rms (ppm of ``interval``) of a mean square and the half-width of the image of its
    interval ``mean_square +- half_width`` (the square root taken at the ends, not of the
    difference)."""
    low, high = math.sqrt(max(mean_square - half_width, 0.0)), math.sqrt(max(mean_square + half_width, 0.0))
    return units.ppm(math.sqrt(max(mean_square, 0.0)) / interval), units.ppm(0.5 * (high - low) / interval)


def point_result(plan: PointPlan, finals: Sequence[Checkpoint]) -> PointResult:
    """Combine the final checkpoints of a point's runs (see the module docstring).

    Parameters
    ----------
    plan : PointPlan
        The point's plan.
    finals : Sequence[Checkpoint]
        The final checkpoint of each run.

    Returns
    -------
    PointResult
        The point's rate stability (ppm) and its confidence half-width.
    """
    blocks = np.array([c.blocks[plan.pilot_blocks :] for c in finals])  # the pilot set the length: left out
    estimate = cv_estimate(plan.linear_mean_square, blocks, plan.sampling.group, plan.sampling.block)
    value, ci = _to_ppm(estimate.mean_square, estimate.half_width, plan.interval)
    sums = np.array([c.sums for c in finals])
    theta0 = plan.interval
    samples = sums[:, 2].sum()

    def ppm(variance: float, sensitivity: float) -> float:
        return units.ppm(math.sqrt(variance * sensitivity) / theta0) if math.isfinite(sensitivity) else math.nan

    variances = {
        "hysteresis": sums[:, 3].sum() / samples,
        "stick-slip": sums[:, 4].sum() / samples,
        "quantization": plan.quantization_step**2 / 12.0,
    }
    causes = {
        k: ppm(v, plan.sensor_sensitivity if k == "quantization" else plan.torque_sensitivity)
        for k, v in variances.items()
    }
    seconds = float(sum(c.tick for c in finals) * plan.period)
    deviations = {k: math.sqrt(v) for k, v in variances.items()}
    return PointResult(
        plan, value, ci, len(finals), seconds, causes, deviations, estimate.mean_square, estimate.half_width,
        estimate.variance_ratio, estimate.batches,
    )  # fmt: skip


# -- scheduling ----------------------------------------------------------------------------------


class _Executor:
    """Submit tasks and collect each result as it finishes: in this process, on a local
    ``spawn`` pool or on a Dask cluster (which re-runs a task whose worker died)."""

    def __init__(self, scheduler: str | None, workers: int | None):
        self._scheduler = scheduler
        self._done: queue.Queue = queue.Queue()
        self._client = self._pool = None
        if scheduler is not None:
            import distributed

            self._client = distributed.Client(scheduler, timeout=DEFAULT_TIMEOUT, set_as_default=False)
        elif (workers or available_cpus()) > 1:
            context = multiprocessing.get_context("spawn")
            self._workers = workers or available_cpus()
            self._pool = concurrent.futures.ProcessPoolExecutor(max_workers=self._workers, mp_context=context)
        self._inline: list = []

    def submit(self, key, func, arg) -> None:
        if self._client is not None:
            future = self._client.submit(func, arg, pure=False)
        elif self._pool is not None:
            with worker_threads(self._workers):  # a worker starts at submit
                future = self._pool.submit(func, arg)
        else:
            self._inline.append((key, func, arg))
            return
        future.add_done_callback(lambda f, key=key: self._done.put((key, f)))

    def next_result(self):
        """The key and result of the next task to finish (a failed task raises here)."""
        if self._inline:
            key, func, arg = self._inline.pop(0)
            return key, func(arg)
        key, future = self._done.get()
        try:
            return key, future.result()
        except Exception as exc:
            lost = scheduler_lost(exc, self._scheduler) if self._client is not None else None
            if lost is not None:
                raise lost from None
            raise

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        if self._client is not None:
            self._client.close()


class _Point:
    """Where the runs of one point are: their last checkpoints and, once every pilot is done,
    the tick they all end at."""

    def __init__(self, plan: PointPlan, runs: int):
        self.plan = plan
        self.latest: list[tuple[int, Checkpoint | None]] = [(-1, None)] * runs
        self.end: int | None = None

    def segments(self) -> list[tuple[int, int]]:
        return self.plan.segments(self.end)

    def decide(self) -> bool:
        """Set the runs' end once every run is past its pilot; True when it was set now."""
        if self.end is not None:
            return False
        checkpoints = [c for _, c in self.latest]
        if any(c is None or c.tick < self.plan.pilot_end for c in checkpoints):
            return False
        self.end = run_ticks(self.plan, checkpoints)
        return True

    def next_task(self, design: Design, seed: int, run: int) -> SegmentTask | None:
        """The run's next segment, or None when it is done or waits for the other pilots."""
        segment, checkpoint = self.latest[run]
        segments = self.segments()
        if segment + 1 >= len(segments):
            return None
        return SegmentTask(
            design, self.plan, len(self.latest), run, segment + 1, segments[segment + 1], seed, checkpoint
        )

    def total(self) -> int:
        return len(self.segments()) * len(self.latest)


def run_sweep(
    design: Design,
    spec: SweepSpec,
    store: Store,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[PointResult]:
    """Simulate every point of ``spec`` (see the module docstring), resuming from ``store``;
    ``progress(done, total)`` is called as segments complete (the total grows as the pilots
    set the runs' lengths). Results in plan order.

    Parameters
    ----------
    design : Design
        The design.
    spec : SweepSpec
        The sweep.
    store : Store
        The checkpoints.
    scheduler : str | None
        Dask scheduler address, or None for a local process pool.
    workers : int | None
        Local processes (None: as many as CPUs).
    progress : Callable[[int, int], None] | None
        Called with the segments done and the total.

    Returns
    -------
    list[PointResult]
        One result per point.
    """
    plans = plan_sweep(design, spec)
    points = [_Point(plan, spec.runs) for plan in plans]
    executor = _Executor(scheduler, workers)
    done = pending = 0

    def submit(point: _Point) -> None:
        nonlocal pending
        for run in range(spec.runs):
            task = point.next_task(design, spec.seed, run)
            if task is not None:
                executor.submit((point.plan.index, run, task.segment), run_segment, task)
                pending += 1

    def report() -> None:
        if progress is not None:
            progress(done, sum(p.total() for p in points))

    try:
        for point in points:
            for run in range(spec.runs):
                latest = store.latest(point.plan.index, run)
                if latest is not None:
                    point.latest[run] = latest
                    done += latest[0] + 1
            point.decide()
            submit(point)
        report()
        while pending:
            (index, run, segment), checkpoint = executor.next_result()
            pending -= 1
            store.save(index, run, segment, checkpoint)
            done += 1
            point = points[index]
            point.latest[run] = (segment, checkpoint)
            if point.decide():
                submit(point)  # every run's extension (this one's included)
            elif point.end is not None or checkpoint.tick < point.plan.pilot_end:
                task = point.next_task(design, spec.seed, run)
                if task is not None:
                    executor.submit((index, run, task.segment), run_segment, task)
                    pending += 1
            report()
    finally:
        executor.close()
    return [point_result(p.plan, [c for _, c in p.latest]) for p in points]
