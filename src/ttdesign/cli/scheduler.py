"""``--scheduler``: the one check of a Dask scheduler address, for every command that takes one
(report, synthesize, the simulated sweep), before any work starts or any folder is made."""

from __future__ import annotations

from ttdesign.analysis.parallel import SchedulerError, check_scheduler
from ttdesign.cli.common import UsageError, nonempty

__all__ = ["scheduler_arg"]


def scheduler_arg(text: str | None) -> str | None:
    """``text`` when a Dask scheduler answers there now (within
    :data:`~ttdesign.analysis.parallel.CHECK_TIMEOUT` s a step), None when not given; else one
    UsageError naming ``--scheduler``."""
    if text is None or nonempty("--scheduler", text) is None:
        return None
    try:
        check_scheduler(text)
    except SchedulerError as exc:
        raise UsageError(f"--scheduler: {exc}; allowed: the address of a running Dask scheduler") from None
    return text
