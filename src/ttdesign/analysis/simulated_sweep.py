"""Fig. 6 by simulation: the nonlinear Diagram at every operating point, checkpointed and
distributed, against the closed form.

A *point* is one axis at one commanded rate (the others hold the rate-test attitude). Its
statistic is the closed form's: the rate stability over the interval theta0 (1 deg),
``sqrt(E[(e(t + T) - e(t))^2]) / theta0`` with ``T = theta0 / rate`` and ``e`` the angle
error against the exact ramp.

How long (:func:`plan_sweep`). A relative precision P (standard error of that rms) needs
``n = ceil(1 / (2 P^2))`` independent samples of ``e(t + T) - e(t)`` (the standard error of an
rms of n independent Gaussian samples is ``1 / sqrt(2 n)``). The angle error decorrelates over
the slowest time constant tau of the closed position loop, so those samples are independent
every ``3 tau`` whatever ``T`` (``2 tau`` for the correlation of the difference, and half as
much again for the correlation of ``e(t + T) - e(t)`` with ``e(t + 2T) - e(t + T)``); a run's
statistic takes ``T`` (to fill the delay line) plus its share of ``n`` such spacings. The point
is simulated as ``runs`` (17)
independent runs, each with its own noise stream, that start at angles evenly spread over one
revolution of the moving axis: the mean over the runs averages every harmonic whose order is
not a multiple of 17/2 (none of the model's) over its phase, as a whole revolution would,
without any run being a revolution long; the spread of the runs' estimates gives the 95%
confidence interval (Student t, 16 degrees of freedom). Each run first settles for a warm-up
(five slowest time constants, at least 2 s) from the steady operating point.

How it runs (:func:`run_sweep`). A run is cut into segments of at most ``segment_ticks``
servo periods; a segment is one task (:func:`run_segment`) that starts from the previous
segment's checkpoint (the Diagram's whole discrete state, the time, and the statistic's
running sums and delay line) and returns the next one. Tasks go to a local process pool or a
Dask cluster; the caller's ``store`` keeps the checkpoints, so an interrupted sweep resumes
where it stopped. The noise is a pure function of (seed, stream, tick) and a segment always
starts from a stored checkpoint, so the result is the same whatever the scheduling, the
worker count or the interruptions.

Which points disagree and why (:class:`PointResult`). A point agrees when the closed form is
inside the simulated 95% interval. For each nonlinear element the runs accumulate what the
linear model does not have: the bearing's drag and the rings' friction deviations from their
steady sliding values (hysteresis, stick-slip) and the sensor's quantization (``q^2 / 12``);
each is turned into ppm with the closed form's sensitivity to white torque (phi2) or sensor
(phi3) noise of that variance, and the largest names the dominant cause of a disagreement.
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
from scipy import stats

from ttdesign.analysis.linearize import MarginalModeError
from ttdesign.analysis.parallel import DEFAULT_TIMEOUT, available_cpus, scheduler_lost
from ttdesign.analysis.rate_stability import RateAnalyzer, check_rate
from ttdesign.analysis.simulate import make_simulator, rate_commands, run_chunks
from ttdesign.design import Design, units
from ttdesign.models.diagram import set_operating_point
from ttdesign.models.fast_diagram import simulation_table
from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.models.params import rate_command, table_model
from ttdesign.models.systems.servo import ServoParams, closed_loop_polynomial
from ttdesign.models.systems.transmission import steady_friction

__all__ = [
    "CAUSES",
    "RUNS",
    "SEGMENT_TICKS",
    "Checkpoint",
    "PointPlan",
    "PointResult",
    "SegmentTask",
    "SweepSpec",
    "Store",
    "interval_sums",
    "plan_sweep",
    "point_result",
    "rms_estimate",
    "run_segment",
    "run_sweep",
]

#: Independent runs per point (a prime: see the module docstring).
RUNS = 17
#: Servo periods per segment at most (1024 s at the default period).
SEGMENT_TICKS = 2**20
#: The nonlinear causes a disagreement is put down to.
CAUSES = ("hysteresis", "stick-slip", "quantization")
#: Running sums of a run, in order.
SUMS = ("interval_sq", "intervals", "error_sq", "rate_error_sq", "samples", "bearing_dev_sq", "ring_dev_sq")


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
        """The spec as plain data (for a checkpoint folder's marker)."""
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
    parts in 10^5 at the lowest rate); ``lag`` the
    interval in servo periods; each run is ``warmup`` periods of settling and then ``ticks``
    periods of statistics (the first ``lag`` of them fill the delay line)."""

    index: int
    axis: int
    requested: float  #: the rate asked for (rad/s): the closed form's operating point
    rate: float
    period: float
    interval: float  #: theta0 (rad)
    lag: int
    warmup: int
    ticks: int
    segment_ticks: int
    closed_form_ppm: float  #: nan where the linear loop is unstable
    torque_sensitivity: float  #: interval variance per unit variance of white torque noise (rad^2 / (N m)^2)
    sensor_sensitivity: float  #: the same for white sensor noise (rad^2 / rad^2)
    quantization_step: float  #: the moving axis's sensor count (rad; 0: none)
    steady_bearing: float  #: the bearing's steady drag at the rate (N m)
    steady_rings: float  #: the rings' steady friction at the rate (N m)
    start: float  #: the moving axis's angle at the start of run 0 (rad)

    @property
    def axis_name(self) -> str:
        return AXIS_NAMES[self.axis]

    def segments(self) -> list[tuple[int, int]]:
        """Tick ranges ``[first, last)`` of the segments of a run: the warm-up, then the
        statistics cut at ``segment_ticks``."""
        out = [(0, self.warmup)]
        first, end = self.warmup, self.warmup + self.ticks
        while first < end:
            out.append((first, min(first + self.segment_ticks, end)))
            first = out[-1][1]
        return out

    def stream(self, run: int) -> int:
        """The noise stream of ``run``: a stable 63-bit number of (axis, rate, run)."""
        text = f"{self.axis}:{self.rate!r}:{run}".encode()
        return int.from_bytes(hashlib.sha256(text).digest()[:8], "little") >> 1


@dataclasses.dataclass
class Checkpoint:
    """The state of a run at ``tick``: the Diagram's discrete state, the last ``lag`` angle
    errors (the interval statistic's delay line) and the running sums ``SUMS``."""

    tick: int
    state: np.ndarray
    tail: np.ndarray
    sums: np.ndarray

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"tick": np.array(self.tick), "state": self.state, "tail": self.tail, "sums": self.sums}

    @classmethod
    def from_arrays(cls, data) -> Checkpoint:
        return cls(int(data["tick"]), np.array(data["state"]), np.array(data["tail"]), np.array(data["sums"]))


@dataclasses.dataclass(frozen=True)
class SegmentTask:
    """Segment ``segment`` of run ``run`` of a point, from ``checkpoint`` (None: the start)."""

    design: Design
    plan: PointPlan
    runs: int
    run: int
    segment: int
    seed: int
    checkpoint: Checkpoint | None


class Store(Protocol):
    """Where the checkpoints live (the caller's; the sweep itself writes no file)."""

    def latest(self, point: int, run: int) -> tuple[int, Checkpoint] | None:
        """The last completed segment of a run and its checkpoint, or None."""

    def save(self, point: int, run: int, segment: int, checkpoint: Checkpoint) -> None:
        """Keep ``checkpoint`` as the state after ``segment``."""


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


def plan_sweep(design: Design, spec: SweepSpec) -> list[PointPlan]:
    """Every point's plan (axes outer to inner, rates as given), see the module docstring."""
    if not 0.0 < spec.precision <= 0.5:
        raise ValueError(f"precision must be > 0 and <= 0.5, got {spec.precision!r}")
    if spec.runs < 2:
        raise ValueError(f"runs must be at least 2 (the interval comes from their spread), got {spec.runs!r}")
    analyzer = RateAnalyzer(design)
    model = analyzer.model
    period = design.simulation.servo_period
    theta0 = design.rate_test.interval
    intervals = math.ceil(1.0 / (2.0 * spec.precision**2))
    plans = []
    for axis in spec.axes:
        for requested in spec.rates:
            check_rate(design, requested)
            rate = rate_command(design, requested).rate
            tau = _slowest_time_constant(model.axes[axis].servo)
            lag = max(round(theta0 / abs(rate) / period), 1)
            spacing = math.ceil(3.0 * tau / period)
            ticks = lag + math.ceil(intervals / spec.runs) * spacing
            warmup = max(math.ceil(5.0 * tau / period), math.ceil(2.0 / period))
            cf, torque, sensor = _sensitivities(analyzer, axis, requested)
            ax = model.axes[axis]
            rings = float(steady_friction(rate, ax.rings))
            plans.append(
                PointPlan(
                    len(plans),
                    axis,
                    float(requested),
                    rate,
                    period,
                    theta0,
                    lag,
                    warmup,
                    ticks,
                    spec.segment_ticks,
                    cf,
                    torque,
                    sensor,
                    float(ax.sensor.resolution),
                    ax.bearing.steady_drag(rate),
                    rings,
                    float(design.rate_test.hold_angles[axis]),
                )
            )
    return plans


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


def interval_sums(lag: int, tail: np.ndarray, chunk: np.ndarray, sums: np.ndarray) -> np.ndarray:
    """Add the squares of ``x[k + lag] - x[k]`` that ``chunk`` completes to ``sums[0]`` and
    their count to ``sums[1]``; ``tail`` holds the samples before it (at most ``lag``).
    Returns the new tail: a stream cut anywhere gives the same sums."""
    x = np.concatenate([tail, chunk])
    if x.size > lag:
        diff = x[lag:] - x[:-lag]
        diff = diff[max(tail.size - lag, 0) :] if tail.size >= lag else diff
        sums[0] += diff @ diff
        sums[1] += diff.size
    return x[-lag:] if x.size >= lag else x


def _accumulate(plan: PointPlan, tail: np.ndarray, sums: np.ndarray, time, signals, command) -> np.ndarray:
    """Add one chunk of logged samples to the running sums; returns the new delay line."""
    axis = plan.axis
    error = signals["state"][:, axis] - (command.start + command.rate * time)
    velocity = signals["state"][:, 3 + axis] - command.rate
    tail = interval_sums(plan.lag, tail, error, sums)
    sums[2] += error @ error
    sums[3] += velocity @ velocity
    sums[4] += error.size
    bearing = signals["bearing_torque"][:, axis] - plan.steady_bearing
    rings = signals["ring_torque"][:, axis] - plan.steady_rings
    sums[5] += bearing @ bearing
    sums[6] += rings @ rings
    return tail


def run_segment(task: SegmentTask) -> Checkpoint:
    """Simulate one segment of a run from its checkpoint and return the next checkpoint."""
    plan = task.plan
    first, last = plan.segments()[task.segment]
    if (task.checkpoint.tick if task.checkpoint is not None else 0) != first:
        raise ValueError(f"segment {task.segment} starts at tick {first}, the checkpoint is at another tick")
    table, simulator, command = _run_setup(task)
    statistics = task.segment > 0
    tail = task.checkpoint.tail if task.checkpoint is not None else np.zeros(0)
    sums = task.checkpoint.sums.copy() if task.checkpoint is not None else np.zeros(len(SUMS))
    start_time = first * plan.period
    for time, signals in run_chunks(table, simulator, (last - first) * plan.period, chunk=4.0):
        keep = time > start_time  # the sample at the start was the previous segment's last
        if statistics and keep.any():
            tail = _accumulate(plan, tail, sums, time[keep], {k: v[keep] for k, v in signals.items()}, command)
    state = _discrete_state(simulator.get_context())
    return Checkpoint(last, state, np.asarray(tail, dtype=float), sums)


# -- results -------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class PointResult:
    """A point's simulated interval statistic (ppm) with its 95% half-width, the closed form,
    whether they agree, and each nonlinear cause's share in ppm (see the module docstring)."""

    plan: PointPlan
    simulated_ppm: float
    ci95_ppm: float
    runs: int
    simulated_seconds: float
    causes_ppm: dict[str, float]
    #: rms deviations from the linear model: bearing and ring torques (N m), quantization (rad)
    deviations: dict[str, float] = dataclasses.field(default_factory=dict)

    @property
    def agrees(self) -> bool:
        """The closed form inside the simulated 95% interval (never where the closed form's
        loop is unstable: it has no value there)."""
        return abs(self.simulated_ppm - self.plan.closed_form_ppm) <= self.ci95_ppm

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


def rms_estimate(mean_squares: np.ndarray) -> tuple[float, float]:
    """The rms of independent runs' mean squares, ``sqrt(mean)``, and its 95% half-width from
    the spread of the runs' rms values (Student t with runs - 1 degrees of freedom)."""
    ms = np.asarray(mean_squares, dtype=float)
    r = ms.size
    half = float(stats.t.ppf(0.975, r - 1) * np.sqrt(ms).std(ddof=1) / math.sqrt(r))
    return math.sqrt(ms.mean()), half


def point_result(plan: PointPlan, finals: Sequence[Checkpoint]) -> PointResult:
    """Combine the final checkpoints of a point's runs (see the module docstring)."""
    sums = np.array([c.sums for c in finals])
    theta0 = plan.interval
    value, ci = rms_estimate(sums[:, 0] / sums[:, 1])
    value, ci = units.ppm(value / theta0), units.ppm(ci / theta0)
    r = len(finals)
    samples = sums[:, 4].sum()

    def ppm(variance: float, sensitivity: float) -> float:
        return units.ppm(math.sqrt(variance * sensitivity) / theta0) if math.isfinite(sensitivity) else math.nan

    variances = {
        "hysteresis": sums[:, 5].sum() / samples,
        "stick-slip": sums[:, 6].sum() / samples,
        "quantization": plan.quantization_step**2 / 12.0,
    }
    causes = {
        k: ppm(v, plan.sensor_sensitivity if k == "quantization" else plan.torque_sensitivity)
        for k, v in variances.items()
    }
    seconds = float((plan.warmup + plan.ticks) * plan.period * r)
    deviations = {k: math.sqrt(v) for k, v in variances.items()}
    return PointResult(plan, value, ci, r, seconds, causes, deviations)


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
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=workers or available_cpus(), mp_context=context
            )
        self._inline: list = []

    def submit(self, key, func, arg) -> None:
        if self._client is not None:
            future = self._client.submit(func, arg, pure=False)
        elif self._pool is not None:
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


def run_sweep(
    design: Design,
    spec: SweepSpec,
    store: Store,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[PointResult]:
    """Simulate every point of ``spec`` (see the module docstring), resuming from ``store``;
    ``progress(done, total)`` is called as segments complete. Results in plan order."""
    plans = plan_sweep(design, spec)
    total = sum(len(p.segments()) for p in plans) * spec.runs
    finals: dict[tuple[int, int], Checkpoint] = {}
    executor = _Executor(scheduler, workers)
    done = 0
    try:
        pending = 0
        for plan in plans:
            for run in range(spec.runs):
                latest = store.latest(plan.index, run)
                segment, checkpoint = (-1, None) if latest is None else latest
                done += segment + 1
                if segment + 1 >= len(plan.segments()):
                    finals[plan.index, run] = checkpoint
                    continue
                task = SegmentTask(design, plan, spec.runs, run, segment + 1, spec.seed, checkpoint)
                executor.submit((plan.index, run, segment + 1), run_segment, task)
                pending += 1
        if progress is not None:
            progress(done, total)
        while pending:
            (point, run, segment), checkpoint = executor.next_result()
            pending -= 1
            store.save(point, run, segment, checkpoint)
            done += 1
            if progress is not None:
                progress(done, total)
            plan = plans[point]
            if segment + 1 < len(plan.segments()):
                task = SegmentTask(design, plan, spec.runs, run, segment + 1, spec.seed, checkpoint)
                executor.submit((point, run, segment + 1), run_segment, task)
                pending += 1
            else:
                finals[point, run] = checkpoint
    finally:
        executor.close()
    return [point_result(p, [finals[p.index, r] for r in range(spec.runs)]) for p in plans]
