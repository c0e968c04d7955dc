"""Map independent tasks over a local process pool or a Dask cluster, results in task order.

Nothing here knows about test tables: :func:`map_tasks` applies a top-level (picklable)
function to each task, and :func:`task_seeds` gives each task its own random seed so that a
result depends only on the seed and the number of tasks, never on where the tasks ran.

- ``scheduler=None``: a local :class:`concurrent.futures.ProcessPoolExecutor` (or the calling
  process itself when there is one task or one worker).
- ``scheduler="tcp://host:port"``: the Dask scheduler at that address (``pip install
  ttdesign[dask]``); every worker must have ttdesign installed.

A script that uses the local pool must guard its entry point with ``if __name__ ==
"__main__":``, because the worker processes are started with ``spawn`` and import it.

Ctrl-C: the worker processes are started with SIGINT blocked (they never see it, so they
print nothing); the calling process gets the KeyboardInterrupt, terminates the workers at
once instead of waiting for their tasks, and re-raises it. Any other failure, or a caller
that stops iterating, ends the pool the same way. On Dask the pending tasks are cancelled.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import functools
import multiprocessing
import os
import signal
import socket
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

__all__ = [
    "CHECK_TIMEOUT",
    "DEFAULT_TIMEOUT",
    "SchedulerError",
    "THREAD_VARIABLES",
    "TaskPool",
    "available_cpus",
    "check_scheduler",
    "iter_tasks",
    "map_tasks",
    "scheduler_lost",
    "task_seeds",
    "worker_threads",
]

#: Seconds to wait for a Dask scheduler to answer before giving up.
DEFAULT_TIMEOUT = 10.0
#: Seconds each step of :func:`check_scheduler` may take (connect, then the scheduler's reply):
#: an unreachable address is refused within twice this.
CHECK_TIMEOUT = 8.0

# Worker processes are started with "spawn": a fresh interpreter that imports only what the
# task needs. "fork" copies the parent as it is, including pydrake's and OpenBLAS's thread
# pools and any lock another thread holds at that instant, and the child can hang on such a
# lock. "forkserver" is safe as well, but it is POSIX-only and its server is one shared
# per-interpreter state (with its own preload list); "spawn" works the same on Linux, macOS
# and Windows and costs about one interpreter start plus the numpy import per worker, which is
# small against tasks that each take tens of milliseconds or more.
_MP_CONTEXT = "spawn"
#: Whether this process is a worker of a local pool (:func:`iter_tasks`, :class:`TaskPool`): its
#: own task lists then run in it, one after another, unless ``workers`` is given. A nested
#: pool would only oversubscribe the CPUs its parent's pool already fills, and each of its
#: processes would pay the interpreter's start and the imports again.
_IN_WORKER = False
#: The same for a task a Dask worker runs in a thread (``_as_worker``): per thread, while it runs.
_TASK = threading.local()


#: The variables the BLAS (OpenBLAS, MKL) and OpenMP libraries read their thread count from
#: when they load.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class SchedulerError(RuntimeError):
    """The requested scheduler cannot be used: Dask is not installed or the address does not answer."""


def available_cpus() -> int:
    """CPUs this process may run on (the affinity mask where the OS has one), at least 1.

    Returns
    -------
    int
        Number of CPUs.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def task_seeds(seed: int, count: int) -> list[int]:
    """``count`` independent 128-bit seeds, one per task, from ``numpy.random.SeedSequence(seed).spawn``.

    Seed i depends only on ``seed`` and i (the first k seeds are the same for any ``count >=
    k``), so a task's random stream does not depend on which process or machine runs it.

    Parameters
    ----------
    seed : int
        Seed, >= 0.
    count : int
        Number of tasks, >= 0.

    Returns
    -------
    list[int]
        The seeds.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise ValueError(f"count must be an integer >= 0, got {count!r}")
    children = np.random.SeedSequence(int(seed)).spawn(int(count))
    return [int.from_bytes(child.generate_state(4, dtype=np.uint32).tobytes(), "little") for child in children]


def map_tasks(
    func: Callable[[Any], Any],
    tasks: Sequence[Any],
    scheduler: str | None = None,
    workers: int | None = None,
    timeout: float = DEFAULT_TIMEOUT,
) -> list[Any]:
    """``[func(task) for task in tasks]``, computed in parallel; results in task order.

    ``func`` must be a module-level function and the tasks picklable. ``scheduler=None`` runs a
    local process pool of ``workers`` processes (default ``min(len(tasks), CPUs)``, or 1 in a
    worker of another such call); with one
    task or ``workers == 1`` everything runs in the calling process. Otherwise ``scheduler`` is
    a Dask scheduler address (``tcp://host:port``) and ``workers`` is ignored: the cluster has
    its own. ``timeout`` (s) bounds the wait for the scheduler to answer.

    Raises :class:`SchedulerError` if Dask is not installed or the scheduler does not answer.

    Parameters
    ----------
    func : Callable[[Any], Any]
        A module-level function of one task.
    tasks : Sequence[Any]
        Picklable tasks.
    scheduler : str | None
        Dask scheduler address, or None for a local process pool.
    workers : int | None
        Local processes (None: ``min(len(tasks), CPUs)``, 1 in a worker of another pool).
    timeout : float
        Wait for the scheduler (s).

    Returns
    -------
    list[Any]
        The results, in task order.
    """
    results: list[Any] = [None] * len(tasks)
    for i, result in iter_tasks(func, tasks, scheduler, workers, timeout):
        results[i] = result
    return results


def _check_dask(scheduler: str, timeout: float) -> None:
    """Dask is installed and ``scheduler`` is a well-formed address; clear errors otherwise."""
    try:
        import distributed  # noqa: F401  (is it installed?)
        from distributed.comm.addressing import get_address_host_port
    except ImportError:
        raise SchedulerError(
            f"scheduler {scheduler!r} needs Dask distributed, which is not installed: pip install ttdesign[dask]"
        ) from None
    if not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ValueError(f"timeout must be a number of seconds > 0, got {timeout!r}")
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise SchedulerError(f"scheduler must be a Dask address such as tcp://127.0.0.1:8786, got {scheduler!r}")
    try:  # a malformed address is refused here: a Client built on one fails noisily later
        get_address_host_port(scheduler)
    except ValueError as exc:
        raise SchedulerError(f"scheduler {scheduler!r} is not a valid Dask address: {exc}") from None


async def _identity(address: str, timeout: float) -> Any:
    """The reply of the process at ``address`` to Dask's ``identity`` message."""
    from distributed.comm import connect

    comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
    try:
        await asyncio.wait_for(comm.write({"op": "identity"}), timeout)
        return await asyncio.wait_for(comm.read(), timeout)
    finally:
        comm.abort()


def check_scheduler(address: str, timeout: float = CHECK_TIMEOUT) -> None:
    """Raise :class:`SchedulerError` unless a Dask scheduler answers at ``address``: Dask is
    installed, the address is well formed, something listens there (a closed TCP port is
    refused at once) and it replies to Dask's ``identity`` message as a scheduler, each step
    within ``timeout`` s. No client is made, so nothing is left to close or to time out later;
    whatever a peer that is not Dask sends back is refused, never raised.

    Parameters
    ----------
    address : str
        Scheduler address (``tcp://host:port``).
    timeout : float
        Wait for each step (s).
    """
    _check_dask(address, timeout)
    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, location = parse_address(address)
    try:
        if scheme == "tcp":
            socket.create_connection(parse_host_port(location), timeout=timeout).close()
        reply = asyncio.run(_identity(address, timeout))
    except (OSError, TimeoutError) as exc:
        detail = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise SchedulerError(f"Dask scheduler {address} did not answer within {timeout:g} s ({detail})") from None
    except Exception:  # whatever the peer sent (a garbage length prefix is a MemoryError)
        reply = None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        raise SchedulerError(f"{address} answered, but not as a Dask scheduler")


def scheduler_lost(exc: BaseException, address: str) -> SchedulerError | None:
    """After ``exc`` from a task's future on the scheduler at ``address``: a
    :class:`SchedulerError` to raise instead when the scheduler is gone (it no longer answers),
    or None when it still does (the task itself failed: ``exc`` is the error).

    Parameters
    ----------
    exc : BaseException
        The exception from the task's future.
    address : str
        Scheduler address.

    Returns
    -------
    SchedulerError | None
        The error to raise, or None.
    """
    if not isinstance(exc, Exception) or isinstance(exc, SchedulerError):
        return None
    try:
        check_scheduler(address, timeout=2.0)
    except SchedulerError:
        return SchedulerError(f"Dask scheduler {address} was lost mid-run ({type(exc).__name__}: {exc})")
    return None


def _client(scheduler: str, timeout: float):
    """A Dask client on ``scheduler`` (checked by :func:`_check_dask`), or a clear error."""
    import distributed

    try:
        return distributed.Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(
            f"Dask scheduler {scheduler} did not answer within {timeout:g} s ({exc}); is it running and reachable?"
        ) from None


def iter_tasks(
    func: Callable[[Any], Any],
    tasks: Sequence[Any],
    scheduler: str | None = None,
    workers: int | None = None,
    timeout: float = DEFAULT_TIMEOUT,
) -> Iterator[tuple[int, Any]]:
    """Like :func:`map_tasks`, but yields ``(index, result)`` as each task finishes (for a
    progress bar); the caller puts them back in order.

    Parameters
    ----------
    func : Callable[[Any], Any]
        A module-level function of one task.
    tasks : Sequence[Any]
        Picklable tasks.
    scheduler : str | None
        Dask scheduler address, or None for a local process pool.
    workers : int | None
        Local processes (None: ``min(len(tasks), CPUs)``, 1 in a worker of another pool).
    timeout : float
        Wait for the scheduler (s).

    Yields
    ------
    tuple[int, Any]
        A task's index and its result, in the order they finish.
    """
    with TaskPool(scheduler, workers, timeout) as pool:
        yield from pool.iter(func, tasks)


class TaskPool:
    """One pool (or one Dask client) for several task lists in turn, as :func:`iter_tasks`
    runs one: its worker processes start once, at the first list that needs them, and each
    pays the interpreter's start and the imports once (the synthesis hands out its candidates
    batch by batch). ``workers``: at most this many processes (default the CPUs, or 1 in a
    worker of another pool). Use it as a context manager; it ends its processes on leaving,
    at once when leaving on an error or a Ctrl-C."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None, timeout: float = DEFAULT_TIMEOUT):
        if scheduler is not None:
            _check_dask(scheduler, timeout)
        elif workers is not None and (
            isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1
        ):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.scheduler, self.timeout = scheduler, timeout
        in_worker = _IN_WORKER or getattr(_TASK, "worker", False)
        self.workers = (1 if in_worker else available_cpus()) if workers is None else int(workers)
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._client: Any = None

    def __enter__(self) -> TaskPool:
        return self

    def __exit__(self, kind: Any, value: Any, traceback: Any) -> None:
        if self._pool is not None:
            if kind is None:
                self._pool.shutdown(wait=True, cancel_futures=True)
            else:
                _terminate(self._pool)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def iter(self, func: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """``(index, func(task))`` for each of ``tasks`` as it finishes (:func:`iter_tasks`).
        On a pool or a cluster the tasks are submitted at once, so the caller may do other work
        before it reads the results; in this process they run as they are read.

        Parameters
        ----------
        func : Callable[[Any], Any]
            A module-level function of one task.
        tasks : Sequence[Any]
            Picklable tasks.

        Returns
        -------
        Iterator[tuple[int, Any]]
            A task's index and its result, in the order they finish.
        """
        tasks = list(tasks)
        if self.scheduler is not None:
            return self._dask(func, tasks) if tasks else iter(())
        if min(len(tasks), self.workers) <= 1:
            return ((i, func(task)) for i, task in enumerate(tasks))
        return self._submit(func, tasks)

    def submit(self, func: Callable[[Any], Any], task: Any) -> Iterator[tuple[int, Any]]:
        """One task, started now on a pool of more than one worker or on the cluster (so that
        the caller prepares the next while it runs; :meth:`iter` runs a list of one in this
        process); in this process it runs when read. Read it as :meth:`iter`'s result.

        Parameters
        ----------
        func : Callable[[Any], Any]
            A module-level function of one task.
        task : Any
            A picklable task.

        Returns
        -------
        Iterator[tuple[int, Any]]
            ``(0, func(task))``.
        """
        if self.scheduler is not None:
            return self._dask(func, [task])
        if self.workers <= 1:
            return ((0, func(t)) for t in [task])
        return self._submit(func, [task])

    def abandon(self) -> None:
        """End the pool's processes now, with whatever they still run (tasks whose results
        will not be read); the next task starts a new pool. On a cluster the tasks are left
        to finish."""
        if self._pool is not None:
            _terminate(self._pool)
            self._pool = None

    def _submit(self, func: Callable[[Any], Any], tasks: list[Any]) -> Iterator[tuple[int, Any]]:
        if self._pool is None:
            context = multiprocessing.get_context(_MP_CONTEXT)
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=context, initializer=_ignore_sigint
            )
        # The workers start (at submit) with SIGINT blocked and their threads set.
        with _sigint_blocked(), worker_threads(self.workers):
            index = {self._pool.submit(func, task): i for i, task in enumerate(tasks)}
        return self._finished(index)

    def _finished(self, index: dict[concurrent.futures.Future, int]) -> Iterator[tuple[int, Any]]:
        try:
            for future in concurrent.futures.as_completed(index):
                yield index[future], future.result()
        except BaseException:
            if self._pool is not None:
                _terminate(self._pool)
                self._pool = None
            raise

    def _dask(self, func: Callable[[Any], Any], tasks: list[Any]) -> Iterator[tuple[int, Any]]:
        assert self.scheduler is not None
        if self._client is None:
            self._client = _client(self.scheduler, self.timeout)
        futures = self._client.map(functools.partial(_as_worker, func), tasks, pure=False)
        return self._dask_results(futures)

    def _dask_results(self, futures: list[Any]) -> Iterator[tuple[int, Any]]:
        assert self.scheduler is not None
        try:
            # In submission order (distributed.as_completed needs a default client, which this
            # module never installs): the tasks still run concurrently on the cluster.
            for i, future in enumerate(futures):
                yield i, future.result()
        except BaseException as exc:
            with contextlib.suppress(Exception):
                self._client.cancel(futures)
            lost = scheduler_lost(exc, self.scheduler)
            if lost is not None:
                raise lost from None
            raise


def _ignore_sigint() -> None:
    """Worker initializer: a Ctrl-C is the parent's to handle; the process is a worker."""
    global _IN_WORKER
    _IN_WORKER = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _as_worker(func: Callable[[Any], Any], task: Any) -> Any:
    """``func(task)`` on a Dask worker, as a worker for its duration, in its thread only (a
    cluster of threads may share the client's process, which must stay what it was)."""
    previous = getattr(_TASK, "worker", False)
    _TASK.worker = True
    try:
        return func(task)
    finally:
        _TASK.worker = previous


@contextlib.contextmanager
def worker_threads(workers: int) -> Iterator[None]:
    """The environment the processes of a pool of ``workers`` start in while the block runs:
    each one's BLAS and OpenMP threads at ``available_cpus() // workers`` (at least 1), unless
    this process's environment already sets them (then they inherit that).

    A worker's OpenBLAS otherwise starts a thread per CPU: with every CPU running a worker
    those threads only take turns with each other's processes (the report's sections used a
    quarter more CPU for no less time). The variables are read when a library loads, so they
    must be in place when the process starts; this process's own libraries keep their threads.

    Parameters
    ----------
    workers : int
        The pool's size.

    Returns
    -------
    Iterator[None]
        The block.
    """
    threads = str(max(1, available_cpus() // max(1, int(workers))))
    added = [name for name in THREAD_VARIABLES if name not in os.environ]
    for name in added:
        os.environ[name] = threads
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread while the block runs: processes started meanwhile inherit
    the mask; a Ctrl-C pressed meanwhile is delivered when the block ends, not lost."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _terminate(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End the pool now: cancel what has not started and terminate the worker processes
    (their tasks may run for minutes; a failure or Ctrl-C must not wait for them)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())  # shutdown() forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for process in procs:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in procs:
        with contextlib.suppress(Exception):
            process.join(timeout=5.0)
