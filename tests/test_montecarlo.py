"""Monte Carlo pointing error (Eq. 1-4): bounds, closed-form distributions, reproducibility, schedulers."""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np
import pytest

from ttdesign.analysis.montecarlo import (
    CHUNK_SAMPLES,
    MAX_SAMPLES,
    ChunkTask,
    draw_chunk,
    histogram,
    pointing_error_batch,
    pointing_monte_carlo,
    run_chunk,
    sample_pointing_errors,
)
from ttdesign.analysis.parallel import THREAD_VARIABLES, SchedulerError, TaskPool, available_cpus, map_tasks, task_seeds
from ttdesign.analysis.pointing import design_worst_case, worst_case
from ttdesign.design import units
from ttdesign.models.kinematics import ErrorSet, convention, pointing_error_exact
from ttdesign.report.pointing_tables import montecarlo_table

A = units.ARCSEC
#: Roundoff of sqrt(tr(dR^T dR)/2) from two products of O(1) rotation entries: each entry carries
#: of order ten roundings of 1.1e-16, so two evaluations agree to about 1e-15 rad.
ROUNDOFF = 1e-15


def test_batch_model_matches_pointing_error_exact():
    """The vectorised model (one error set per sample) is pointing.pointing_error_exact sample by
    sample, for every convention and for small and large errors."""
    for orth in ("table3", "k2_fixed", "k3_base"):
        for wob in ("table3", "alternate"):
            conv = convention(orth, wob)
            for peak in (0.02 * A, 100.0 * A):
                angles, signed = draw_chunk(np.full(9, peak), seed=11, size=40)
                batch = pointing_error_batch(angles, signed, conv)
                single = np.array([float(pointing_error_exact(angles[i], signed[i], conv)) for i in range(40)])
                np.testing.assert_allclose(batch, single, rtol=0.0, atol=ROUNDOFF)


def test_draws_are_uniform_within_the_tolerances():
    """Signed errors uniform on [-m, m]: mean 0, mean square m^2/3; angles uniform on [0, 2 pi):
    mean pi, variance pi^2/3. Each moment within 4 standard errors of its closed form."""
    m = np.array([1.0, 2.0, 3.0, 0.5, 0.25, 4.0, 1.5, 2.5, 0.0]) * A
    n = CHUNK_SAMPLES
    angles, signed = draw_chunk(m, seed=3, size=n)
    assert signed.shape == (n, 9) and angles.shape == (n, 3)
    assert np.all(np.abs(signed) <= m) and np.all(signed[:, 8] == 0.0)
    assert np.all((angles >= 0.0) & (angles < 2.0 * math.pi))
    live = m > 0
    # Uniform on [-m, m]: sd(s) = m/sqrt(3); s^2 has variance m^4 (1/5 - 1/9).
    assert np.all(np.abs(signed[:, live].mean(axis=0)) <= 4 * m[live] / math.sqrt(3 * n))
    msq = (signed[:, live] ** 2).mean(axis=0)
    assert np.all(np.abs(msq - m[live] ** 2 / 3) <= 4 * m[live] ** 2 * math.sqrt((1 / 5 - 1 / 9) / n))
    assert np.all(np.abs(angles.mean(axis=0) - math.pi) <= 4 * math.pi / math.sqrt(3 * n))


def test_every_sample_is_below_the_certified_worst_case(design):
    """The certificate bounds the exact error at every angle and sign, hence every sample."""
    result = pointing_monte_carlo(design, samples=40_000, seed=1)
    wc, _, _ = design_worst_case(design)
    assert result.worst_case_arcsec == pytest.approx(wc.value / A, rel=1e-15)
    assert result.worst_case_bound_arcsec == pytest.approx(wc.upper_bound / A, rel=1e-15)
    assert result.errors_arcsec.shape == (40_000,) and result.errors_arcsec.dtype == np.float64
    assert np.all(result.errors_arcsec >= 0.0)
    assert result.max * A <= wc.upper_bound + ROUNDOFF


def test_unequal_errors_stay_below_their_worst_case():
    """Same bound for an unequal error mix with the base-tilt convention (outer angle searched too)."""
    errors = ErrorSet((0.5 * A, 0.1 * A, 0.3 * A), (0.2 * A, 0.4 * A, 0.05 * A), (0.3 * A, 0.2 * A, 0.1 * A))
    conv = convention("k3_base", "alternate")
    wc = worst_case(errors, conv)
    values = sample_pointing_errors(errors, conv, samples=CHUNK_SAMPLES, seed=5)
    assert values.max() <= wc.upper_bound + ROUNDOFF


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_single_encoder_error_distribution(axis):
    """Encoder error e of one axis alone: the joint turns by q + e, so dR = P (R(q) - R(q + e)) Q with
    P, Q rotations and ||dR||_F^2 = ||I - R(e)||_F^2 = 4 (1 - cos e); the pointing error
    sqrt(||dR||_F^2 / 2) = 2 |sin(e / 2)| does not depend on the angles. With e uniform on [-t, t],
    |e| is uniform on [0, t] and P(X <= x) = 2 arcsin(x / 2) / t on [0, 2 sin(t / 2)].
    Kolmogorov-Smirnov distance below 1.95 / sqrt(n) (the 0.1% critical value)."""
    t = 2.0 * A
    encoder = [0.0, 0.0, 0.0]
    encoder[axis] = t
    x = np.sort(sample_pointing_errors(ErrorSet(tuple(encoder)), convention(), samples=CHUNK_SAMPLES, seed=9))
    n = x.size
    assert x[-1] <= 2.0 * math.sin(t / 2.0) + ROUNDOFF
    cdf = 2.0 * np.arcsin(x / 2.0) / t
    ks = max(np.max(np.arange(1, n + 1) / n - cdf), np.max(cdf - np.arange(n) / n))
    assert ks < 1.95 / math.sqrt(n)


def test_single_orthogonality_error_mean_and_mean_square():
    """K1 alone (table3: tilts the middle axis about x by k): R' = Rz(a) T Ry(b) T^T Rx(g), T = Rx(k).
    To first order T Ry T^T - Ry = Ry [k (Ry^T x - x)]x, with |Ry(b)^T x - x| = 2 |sin(b / 2)|: the
    pointing error is X = 2 |k| |sin(b / 2)| (relative correction O(k) ~ 1e-5). For k uniform on
    [-t, t] and b uniform on [0, 2 pi), independent: E[X] = (t / 2)(4 / pi) = 2 t / pi,
    E[X^2] = (t^2 / 3) * 2 = 2 t^2 / 3, E[X^4] = (t^4 / 5)(16 * 3 / 8) = 6 t^4 / 5. Mean and mean
    square within 4 standard errors."""
    t = 1.0 * A
    x = sample_pointing_errors(ErrorSet(orthogonality=(0.0, t, 0.0)), convention(), samples=40_000, seed=2)
    n = x.size
    mean_se = t * math.sqrt((2 / 3 - 4 / math.pi**2) / n)
    msq_se = t**2 * math.sqrt((6 / 5 - 4 / 9) / n)
    assert abs(x.mean() - 2 * t / math.pi) <= 4 * mean_se
    assert abs((x**2).mean() - 2 * t**2 / 3) <= 4 * msq_se


def test_seeds_depend_only_on_seed_and_index():
    """task_seeds is SeedSequence(seed).spawn: child i has spawn key (i,), whatever the count."""
    seeds = task_seeds(7, 5)
    assert len(set(seeds)) == 5
    assert task_seeds(7, 3) == seeds[:3]
    for i, value in enumerate(seeds):
        state = np.random.SeedSequence(7, spawn_key=(i,)).generate_state(4, dtype=np.uint32)
        assert value == int.from_bytes(state.tobytes(), "little")
    assert task_seeds(8, 1) != seeds[:1]


def test_chunks_are_seeded_by_index():
    """Sample block i is exactly run_chunk of the i-th seed (the last chunk may be short)."""
    errors, conv = ErrorSet.uniform(0.02 * A, 0.02 * A, 0.02 * A), convention()
    values = sample_pointing_errors(errors, conv, samples=CHUNK_SAMPLES + 1000, seed=4)
    second = run_chunk(ChunkTask(tuple(errors.vector()), conv, task_seeds(4, 2)[1], 1000))
    assert np.array_equal(values[CHUNK_SAMPLES:], second)


def test_same_seed_same_samples_any_worker_count(design):
    """Same seed: bitwise identical in-process and on two local processes; another seed differs."""
    one = pointing_monte_carlo(design, samples=2 * CHUNK_SAMPLES, seed=12, workers=1)
    again = pointing_monte_carlo(design, samples=2 * CHUNK_SAMPLES, seed=12, workers=1)
    two = pointing_monte_carlo(design, samples=2 * CHUNK_SAMPLES, seed=12, workers=2)
    other = pointing_monte_carlo(design, samples=2 * CHUNK_SAMPLES, seed=13, workers=1)
    assert one.chunks == 2
    assert np.array_equal(one.errors_arcsec, again.errors_arcsec)
    assert one.errors_arcsec.tobytes() == two.errors_arcsec.tobytes()
    assert not np.array_equal(one.errors_arcsec, other.errors_arcsec)


def test_dask_cluster_matches_local(design):
    """A two-process Dask LocalCluster on loopback gives the local samples bit for bit."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        remote = pointing_monte_carlo(design, samples=2 * CHUNK_SAMPLES, seed=21, scheduler=cluster.scheduler_address)
    finally:
        cluster.close()
    local = pointing_monte_carlo(design, samples=2 * CHUNK_SAMPLES, seed=21, workers=1)
    assert remote.errors_arcsec.tobytes() == local.errors_arcsec.tobytes()


def test_unreachable_scheduler_is_a_clear_error(design):
    """Nothing listens on the discard port: SchedulerError naming the address within the timeout."""
    pytest.importorskip("distributed")
    address = "tcp://127.0.0.1:9"
    start = time.perf_counter()
    with pytest.raises(SchedulerError, match=address):
        pointing_monte_carlo(design, samples=100, scheduler=address, timeout=1.0)
    assert time.perf_counter() - start < 5.0
    with pytest.raises(SchedulerError, match="not a valid Dask address"):
        map_tasks(abs, [1, 2], scheduler="nonsense://x:1")


def test_missing_dask_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(SchedulerError, match=r"pip install ttdesign\[dask\]"):
        map_tasks(abs, [1, 2], scheduler="tcp://127.0.0.1:8786")


def _pid(_: int) -> int:
    return os.getpid()


def _nested_pids(_: int) -> tuple[int, list[int]]:
    """A pool worker's pid and the pids its own task list (default workers) ran in."""
    return os.getpid(), map_tasks(_pid, [0, 1, 2])


def test_a_workers_own_task_list_runs_in_the_worker():
    """No pool inside a pool (the synthesis tunes candidates in workers, each tuning three axes):
    a worker's task list runs in the worker itself unless it asks for workers."""
    results = map_tasks(_nested_pids, [0, 1], workers=2)
    assert {outer for outer, _ in results} != {os.getpid()}
    for outer, inner in results:
        assert inner == [outer] * 3


def _pool_size(_: int) -> int:
    return TaskPool().workers


def test_a_dask_task_is_a_worker_in_its_own_thread_only():
    """A cluster of threads (Dask's processes=False) runs tasks in the client's own process:
    the task's own lists run serially, and the client stays free to use its CPUs after."""
    from ttdesign.analysis.parallel import _as_worker

    assert _as_worker(_pool_size, 0) == 1
    assert TaskPool().workers == available_cpus()


def test_a_task_pool_starts_its_workers_once_for_several_lists():
    """The synthesis's batches on one TaskPool: the second list runs in the processes the first
    started (none started again), results in task order once sorted by index."""
    with TaskPool(workers=2) as pool:
        first = dict(pool.iter(_pid, range(4)))
        second = dict(pool.iter(_pid, range(4)))
        assert sorted(pool.iter(math.factorial, [3, 4])) == [(0, 6), (1, 24)]
    assert os.getpid() not in first.values()
    assert set(second.values()) <= set(first.values()) and len(set(first.values())) <= 2


def test_submitted_tasks_run_side_by_side_and_an_abandoned_pool_ends_at_once():
    """``TaskPool.submit`` starts a task on the pool at once (the synthesis screens the next
    candidate while the last one tunes) and each is read on its own; ``abandon`` ends a task
    nobody will read without waiting for it (a minute's sleep here), and the next submission
    starts a new pool. On one worker a submitted task runs in this process when read."""
    with TaskPool(workers=2) as pool:
        first, second = pool.submit(_pid, 0), pool.submit(_pid, 1)
        ((_, pid_a),), ((_, pid_b),) = tuple(first), tuple(second)  # each read to its end
        assert os.getpid() not in (pid_a, pid_b)
        pool.submit(time.sleep, 60.0)
        start = time.monotonic()
        pool.abandon()
        assert tuple(pool.submit(math.factorial, 5)) == ((0, 120),)
    assert time.monotonic() - start < 30.0  # the sleep was ended, not waited for at the pool's end
    with TaskPool(workers=1) as pool:
        assert tuple(pool.submit(_pid, 0)) == ((0, os.getpid()),)


def test_pool_workers_start_with_their_share_of_the_cpus_as_blas_threads(monkeypatch):
    """Each of a pool's workers starts with ``cpus // workers`` BLAS and OpenMP threads (OpenBLAS
    reads the variable when it loads), a value this process's environment sets is inherited as
    it is, and this process's environment is left as it was."""
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    share = str(max(1, available_cpus() // 2))
    with TaskPool(workers=2) as pool:
        seen = dict(pool.iter(os.getenv, list(THREAD_VARIABLES)))
    assert [seen[i] for i in range(len(THREAD_VARIABLES))] == [share, "3", share]
    assert [os.environ.get(name) for name in THREAD_VARIABLES] == [None, "3", None]


def test_map_tasks_keeps_order_in_process_and_on_a_pool():
    tasks = [5, -3, 0, 8, -1]
    assert map_tasks(abs, tasks, workers=1) == [5, 3, 0, 8, 1]
    assert map_tasks(math.factorial, [6, 2, 4], workers=2) == [720, 2, 24]
    with pytest.raises(ValueError, match="workers"):
        map_tasks(abs, tasks, workers=0)


@pytest.mark.parametrize("samples", [0, -5, MAX_SAMPLES + 1, 2.5, True, "100", None])
def test_invalid_samples(design, samples):
    with pytest.raises(ValueError, match=r"samples must be an integer in 1\.\.10000000"):
        pointing_monte_carlo(design, samples=samples)


@pytest.mark.parametrize("seed", [-1, 1.0, "0", None, False])
def test_invalid_seed(design, seed):
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        pointing_monte_carlo(design, samples=10, seed=seed)


def test_table_and_histogram(design):
    result = pointing_monte_carlo(design, samples=10_000, seed=6)
    table = montecarlo_table(result)
    assert table.name == "pointing_montecarlo"
    rows = {row[0]: row for row in table.rows}
    wc = result.worst_case_arcsec
    assert rows["certified worst case"][1] == wc and rows["certified worst case"][2] == 1.0
    assert rows["goal"][1] == pytest.approx(design.pointing.goal / A, rel=1e-15)
    assert rows["mean"][2] == pytest.approx(float(np.mean(result.errors_arcsec)) / wc, rel=1e-12)
    ordered = [rows[k][1] for k in ("50th percentile", "95th percentile", "99th percentile", "99.9th percentile")]
    assert ordered == sorted(ordered) and ordered[-1] <= rows["max of samples"][1] <= rows["certified upper bound"][1]
    assert rows["50th percentile"][3] == 0.5 and rows["max of samples"][3] == 0.0
    text = " ".join(table.notes)
    assert "seed 6" in text and "10000 samples" in text and "1 chunks" in text and "uniform" in text
    counts, edges = histogram(result, bins=60)
    assert counts.sum() == 10_000 and edges.size == 61
    assert edges[0] == 0.0 and edges[-1] == pytest.approx(result.worst_case_bound_arcsec, rel=1e-15)
    with pytest.raises(ValueError):
        result.errors_arcsec[0] = 0.0
