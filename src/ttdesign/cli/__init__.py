"""The ``ttdesign`` command line.

Every command takes ``--design FILE`` and ``--set KEY=VALUE`` (dotted keys, repeatable).
Every value is checked before any work starts, command-line numbers against the same ranges
and with the same one-line message as the design keys, and every output path against the
output rules of :mod:`ttdesign.report.outputs`. Exit status: 0 done; 1 a goal or the loop's
stability not met; 2 bad input (one line ``ttdesign: error: ...`` naming the key or option
and the allowed range); 130 interrupted (Ctrl-C), with nothing half-written.

Start-up is light: this package and :mod:`ttdesign.cli.parser` import only the standard
library and the design layer, so ``--help`` and argument errors need neither Drake, SciPy
nor Matplotlib; the chosen command's module (``ttdesign.cli.<command>``) is imported after
the Ctrl-C handler is in place, and imports what that command needs.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any

from ttdesign.cli.common import EXIT_BAD_INPUT, EXIT_GOAL_NOT_MET, EXIT_INTERRUPTED, UsageError, fail
from ttdesign.cli.parser import build_parser
from ttdesign.design import DesignError
from ttdesign.report import outputs
from ttdesign.report.outputs import OutputError

__all__ = ["EXIT_BAD_INPUT", "EXIT_GOAL_NOT_MET", "EXIT_INTERRUPTED", "build_parser", "main"]


def _on_sigint(signum: int, frame: Any) -> None:
    outputs.note_interrupt()
    raise KeyboardInterrupt


def _command(args: Any):
    """The function that runs ``args``'s command, from its module (imported now: the heavy
    imports of one command only, after the Ctrl-C handler is in place)."""
    module, name = args.func.split(":")
    function = getattr(importlib.import_module(f"ttdesign.cli.{module}"), name)
    if outputs.interrupt_requested():  # a Ctrl-C during the imports that a library swallowed
        raise KeyboardInterrupt
    return function


def _run(argv: Sequence[str] | None) -> int:
    """Parse and run one command; every failure the user can act on is one line."""

    try:
        args = build_parser().parse_args(argv)
        return int(_command(args)(args))
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        # A Ctrl-C that a library turned into another error (pybind11 reports a module whose
        # initialisation was interrupted as "ImportError: initialization failed") is the Ctrl-C.
        if outputs.interrupt_requested():
            raise KeyboardInterrupt from None
        return _failure(exc)


def _failure(exc: BaseException) -> int:
    """The one line and exit status of a command that failed with ``exc``."""
    if isinstance(exc, (DesignError, UsageError, OutputError)):
        return fail(EXIT_BAD_INPUT, f"error: {exc}")
    if isinstance(exc, SystemExit):  # --help (0), or a library that exits: never a bare exit
        if exc.code in (0, None):
            return 0
        return fail(EXIT_BAD_INPUT, f"error: {exc.code}" if isinstance(exc.code, str) else "error: stopped")
    if isinstance(exc, OSError):  # a write the checks could not foresee (disk full, a file removed)
        where = f" {exc.filename}" if exc.filename else ""
        return fail(EXIT_BAD_INPUT, f"error: cannot write{where}: {exc.strerror or exc}")
    if isinstance(exc, Exception):
        return _unexpected(exc)
    raise exc


def _is(exc: Exception, module: str, name: str) -> bool:
    """Whether ``exc`` is ``module.name`` (never true when the module was not imported: then
    nothing could have raised it, and it is not imported just to ask)."""
    loaded = sys.modules.get(module)
    return loaded is not None and isinstance(exc, getattr(loaded, name))


def _unexpected(exc: Exception) -> int:
    """Errors of the models: one line, the status that says what kind."""

    if _is(exc, "ttdesign.models.plant", "PlantError"):
        return fail(EXIT_BAD_INPUT, f"error: {exc}")
    if _is(exc, "ttdesign.analysis.parallel", "SchedulerError"):  # checked up front: lost mid-run
        return fail(EXIT_GOAL_NOT_MET, f"error: {exc}")
    if _is(exc, "ttdesign.analysis.linearize", "MarginalModeError"):  # the loop, not the input, is the problem
        return fail(EXIT_GOAL_NOT_MET, f"{exc} (`ttdesign report` reports such points as failures)")
    if os.environ.get("TTDESIGN_TRACEBACK"):
        raise exc
    message = " ".join(str(exc).split()) or type(exc).__name__
    if message.startswith("Failure at "):  # a Drake condition: its text, not its source line
        message = "Drake: " + message.split(": ", 1)[-1]
    return fail(
        EXIT_GOAL_NOT_MET,
        f"error: the computation failed ({type(exc).__name__}: {message}); set TTDESIGN_TRACEBACK=1 to see where",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ttdesign`` with ``argv``; return the exit status (0, 1, 2, or 130 interrupted).

    Ctrl-C is one line and 130, also when a library swallowed its KeyboardInterrupt."""

    outputs.clear_interrupt()
    installed, previous = False, None
    try:
        try:
            previous = signal.signal(signal.SIGINT, _on_sigint)
            installed = True
        except ValueError:  # not the main thread: no signals here
            pass
        code = _run(argv)
        if outputs.interrupt_requested():
            raise KeyboardInterrupt
        return code
    except KeyboardInterrupt:
        return fail(EXIT_INTERRUPTED, "interrupted; nothing half-written")
    finally:
        outputs.clear_interrupt()  # consumed: the next command in this process starts afresh
        if installed:
            signal.signal(signal.SIGINT, previous)
