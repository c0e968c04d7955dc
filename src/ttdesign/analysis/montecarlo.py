"""Monte Carlo distribution of the static pointing error (Eq. 1-4) next to its certified worst case.

The certified worst case (:func:`ttdesign.models.kinematics.worst_case`) is the largest pointing error
over every gimbal angle and every sign of the nine peak errors. A built table has one fixed set
of errors somewhere inside the tolerances and is pointed at many angles, so the spread of the
pointing error is also of interest. Here each sample draws

- the nine signed errors (encoder, orthogonality, wobble of the outer, middle and inner axes,
  in :meth:`ErrorSet.vector` order), each independently uniform on ``[-peak, +peak]`` (the
  design's tolerances are peak values), and
- the three gimbal angles, each independently uniform on ``[0, 2 pi)``,

and evaluates the exact rotation model of Eq. 1-4: the worst pointing error over directions,
``sqrt(tr(dR^T dR) / 2)`` with ``dR = R0 - R'`` (the measure of
:func:`ttdesign.models.kinematics.pointing_error_exact`).

Samples are drawn in fixed chunks of :data:`CHUNK_SAMPLES`; chunk i uses the i-th seed of
:func:`ttdesign.analysis.parallel.task_seeds`. The samples therefore depend only on ``(seed,
samples)``: they are bitwise the same in the calling process, on a local process pool of any
size or on a Dask cluster (given the same numpy build on every worker). The rotation products
are written out elementwise in a fixed order, so no BLAS kernel or memory alignment can change
a rounding.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

from ttdesign.analysis.parallel import DEFAULT_TIMEOUT, map_tasks, task_seeds
from ttdesign.analysis.pointing import design_worst_case
from ttdesign.design import Design, units
from ttdesign.models.kinematics import ERROR_KINDS, JOINT_AXES, Convention, ErrorSet

__all__ = [
    "CHUNK_SAMPLES",
    "MAX_SAMPLES",
    "ChunkTask",
    "MonteCarloResult",
    "draw_chunk",
    "histogram",
    "pointing_error_batch",
    "pointing_monte_carlo",
    "run_chunk",
    "sample_pointing_errors",
]

#: Samples per chunk (the unit of work and of seeding). Changing it changes the samples.
CHUNK_SAMPLES = 20_000
#: Largest sample count accepted.
MAX_SAMPLES = 10_000_000

A = units.ARCSEC
_ENCODER = ERROR_KINDS.index("encoder") * 3


# -- the exact model, vectorised over samples ------------------------------------------------
# Matrices are stored component first, shape (3, 3, N), so every entry is a contiguous array.


def _rot(direction: int, angle: np.ndarray) -> np.ndarray:
    """Rotations about principal axis ``direction`` by ``angle`` (N,), rad; shape (3, 3, N)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((3, 3, angle.shape[0]))
    i, j = (direction + 1) % 3, (direction + 2) % 3
    out[direction, direction] = 1.0
    out[i, i], out[j, j] = c, c
    out[j, i], out[i, j] = s, -s
    return out


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Stacked 3x3 products ``a @ b`` for (3, 3, N) arrays, summed in a fixed order."""
    return a[:, 0, None] * b[None, 0] + a[:, 1, None] * b[None, 1] + a[:, 2, None] * b[None, 2]


def pointing_error_batch(angles: np.ndarray, signed_errors: np.ndarray, conv: Convention) -> np.ndarray:
    """Exact pointing error (Eq. 1-4, :func:`~ttdesign.models.kinematics.pointing_error_exact`) per sample.

    ``angles`` (N, 3) gimbal angles (outer, middle, inner), ``signed_errors`` (N, 9) in
    :meth:`ErrorSet.vector` order, both rad. Returns ``sqrt(tr(dR^T dR) / 2)`` (N,), rad, with
    the as-built rotation R' built exactly as :func:`~ttdesign.models.kinematics.as_built_rotation`.
    """
    angles = np.asarray(angles, dtype=float)
    e = np.asarray(signed_errors, dtype=float)
    if angles.ndim != 2 or angles.shape[1] != 3 or e.shape != (angles.shape[0], 9):
        raise ValueError(f"expected angles (N, 3) and signed errors (N, 9), got {angles.shape} and {e.shape}")
    e = np.ascontiguousarray(e.T)
    nominal = _rot(JOINT_AXES[0], angles[:, 0])
    built = None
    for i, joint in enumerate(conv.joints):
        if i:
            nominal = _mul(nominal, _rot(JOINT_AXES[i], angles[:, i]))
        for f in joint.pre:
            r = _rot(f.direction, e[f.index])
            built = r if built is None else _mul(built, r)
        tilt = None
        for f in joint.tilt:
            r = _rot(f.direction, e[f.index])
            tilt = r if tilt is None else _mul(tilt, r)
        q = _rot(JOINT_AXES[i], angles[:, i] + e[_ENCODER + i])
        if tilt is not None:
            q = _mul(_mul(tilt, q), tilt.transpose(1, 0, 2))
        built = q if built is None else _mul(built, q)
        for f in joint.post:
            built = _mul(built, _rot(f.direction, e[f.index]))
    d = nominal - built
    total = np.zeros(angles.shape[0])
    for i in range(3):
        for j in range(3):
            total = total + d[i, j] * d[i, j]
    return np.sqrt(total / 2.0)


# -- chunks ---------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ChunkTask:
    """One chunk of samples: the nine peak errors (rad), the convention, its seed and its size."""

    magnitudes: tuple[float, ...]
    convention: Convention
    seed: int
    size: int


def draw_chunk(magnitudes: np.ndarray, seed: int, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The random inputs of one chunk: angles (size, 3) uniform on [0, 2 pi) and signed errors
    (size, 9) uniform on [-m_j, +m_j], both rad, from ``numpy.random.default_rng(seed)``."""
    m = np.asarray(magnitudes, dtype=float)
    rng = np.random.default_rng(seed)
    signed = rng.uniform(-1.0, 1.0, size=(size, 9)) * m
    angles = rng.uniform(0.0, 2.0 * math.pi, size=(size, 3))
    return angles, signed


def run_chunk(task: ChunkTask) -> np.ndarray:
    """Pointing errors (rad) of one chunk; the unit of work sent to a process or a Dask worker."""
    angles, signed = draw_chunk(np.array(task.magnitudes), task.seed, task.size)
    return pointing_error_batch(angles, signed, task.convention)


def _check_int(name: str, value: object, low: int, high: int | None) -> int:
    allowed = f"an integer in {low}..{high}" if high is not None else f"an integer >= {low}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    number = int(value)
    if number < low or (high is not None and number > high):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return number


def _chunk_sizes(samples: int) -> list[int]:
    count = -(-samples // CHUNK_SAMPLES)
    return [CHUNK_SAMPLES] * (count - 1) + [samples - CHUNK_SAMPLES * (count - 1)]


def sample_pointing_errors(
    errors: ErrorSet,
    conv: Convention,
    samples: int = 200_000,
    seed: int = 0,
    scheduler: str | None = None,
    workers: int | None = None,
    timeout: float = DEFAULT_TIMEOUT,
) -> np.ndarray:
    """``samples`` exact pointing errors (rad) for errors uniform within the peaks ``errors``
    and angles uniform on [0, 2 pi) (Eq. 1-4); see :func:`pointing_monte_carlo`."""
    samples = _check_int("samples", samples, 1, MAX_SAMPLES)
    seed = _check_int("seed", seed, 0, None)
    m = tuple(float(v) for v in errors.vector())
    sizes = _chunk_sizes(samples)
    tasks = [ChunkTask(m, conv, s, n) for s, n in zip(task_seeds(seed, len(sizes)), sizes, strict=True)]
    return np.concatenate(map_tasks(run_chunk, tasks, scheduler=scheduler, workers=workers, timeout=timeout))


# -- result ---------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Sampled pointing errors (arcsec) of one design, with its certified worst case and goal."""

    samples: int
    seed: int
    chunks: int
    errors_arcsec: np.ndarray  #: every sample, float64, read-only
    worst_case_arcsec: float  #: certified worst case over angles and signs (attained value)
    goal_arcsec: float  #: the design's pointing goal
    worst_case_bound_arcsec: float = math.nan  #: certified upper bound of the worst case
    tolerances_arcsec: tuple[float, ...] = ()  #: the nine peak errors, ErrorSet.vector order
    convention: str = ""

    @property
    def mean(self) -> float:
        """Mean pointing error, arcsec."""
        return float(np.mean(self.errors_arcsec))

    @property
    def rms(self) -> float:
        """Root mean square pointing error, arcsec."""
        return float(np.sqrt(np.mean(self.errors_arcsec**2)))

    @property
    def max(self) -> float:
        """Largest sampled pointing error, arcsec."""
        return float(np.max(self.errors_arcsec))

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile (0-100) of the samples, arcsec (linear interpolation)."""
        if not 0.0 <= float(q) <= 100.0:
            raise ValueError(f"q must be in 0..100, got {q!r}")
        return float(np.percentile(self.errors_arcsec, float(q)))

    def fraction_above(self, level: float) -> float:
        """Fraction of samples whose pointing error exceeds ``level`` (arcsec)."""
        return float(np.count_nonzero(self.errors_arcsec > float(level)) / self.errors_arcsec.size)


def pointing_monte_carlo(
    design: Design,
    samples: int = 200_000,
    seed: int = 0,
    scheduler: str | None = None,
    workers: int | None = None,
    timeout: float = DEFAULT_TIMEOUT,
) -> MonteCarloResult:
    """Monte Carlo distribution of the exact pointing error (Eq. 1-4) of ``design``.

    Each sample draws the nine signed errors independently uniform on ``[-peak, +peak]`` (the
    ``[pointing]`` tolerances) and the three gimbal angles uniform on ``[0, 2 pi)``.
    ``samples`` is an integer in 1..10 000 000, ``seed`` an integer >= 0; the samples depend on
    nothing else. ``scheduler``, ``workers`` and ``timeout`` (s) are those of
    :func:`ttdesign.analysis.parallel.map_tasks`. Values in the result are in arcsec.
    """
    samples = _check_int("samples", samples, 1, MAX_SAMPLES)
    seed = _check_int("seed", seed, 0, None)
    wc, errors, conv = design_worst_case(design)
    values = sample_pointing_errors(errors, conv, samples, seed, scheduler, workers, timeout) / A
    values.setflags(write=False)
    return MonteCarloResult(
        samples=samples,
        seed=seed,
        chunks=len(_chunk_sizes(samples)),
        errors_arcsec=values,
        worst_case_arcsec=float(wc.value) / A,
        goal_arcsec=float(design.pointing.goal) / A,
        worst_case_bound_arcsec=float(wc.upper_bound) / A,
        tolerances_arcsec=tuple(float(v) / A for v in errors.vector()),
        convention=conv.name,
    )


def histogram(result: MonteCarloResult, bins: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Counts and bin edges (arcsec) of the samples on [0, certified upper bound], for a figure."""
    bins = _check_int("bins", bins, 1, None)
    bound = result.worst_case_bound_arcsec
    top = max(bound if math.isfinite(bound) else 0.0, result.max)
    top = top if top > 0 else 1.0  # all samples zero: any positive range
    counts, edges = np.histogram(result.errors_arcsec, bins=bins, range=(0.0, top))
    return counts, edges
