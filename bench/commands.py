"""Benchmark: whole ``ttdesign`` processes on the default design, each against a baseline run
in the same script (the interpreter alone, and the import of every module the former eager
command line loaded), so that a slow minute of the machine shows in both.

    python bench/commands.py [--skip-slow]

Rows: ``--help``, ``pointing``, ``check --no-tune`` (the compliance with its fixes on the
file's loop), ``check`` (the what-if: tuning included), ``tune --json`` (three axes),
``sweep`` (closed form, 75 points), ``report --no-cache`` and ``synthesize`` (``--skip-slow``
leaves these two out), then the report again with every worker's BLAS at a thread per CPU (as
before the pool set them: a baseline for that change). Each is timed as a whole process
(start-up, imports, work, exit), the best of ``ROUNDS`` runs for the quick ones, one run for
the long ones; the last column is the time over the baseline's. Prints the CPU count and the
load average at the start.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ttdesign.analysis.parallel import THREAD_VARIABLES, available_cpus

#: Runs of each quick command (the best is kept: the machine's noise only adds).
ROUNDS = 3
#: Every module the command line imported before its commands were split (the old start-up).
EAGER = "import ttdesign.report.pipeline, ttdesign.optimization.synthesis, ttdesign.analysis.limit, scipy.stats"
#: The rate analysis's import (what every command that builds a Diagram pays) as it is, and
#: with pydrake's own template-scope lookup put back before the systems define their templates
#: (``ttdesign.models.systems._template_scope``; the package's ``__init__`` installs the fast one).
RATE_IMPORT = "import ttdesign.analysis.rate_stability"
RATE_IMPORT_STACK = (
    "import inspect, pydrake.common.cpp_template as c, pydrake.systems.scalar_conversion as s\n"
    "def stack(frame=2):\n    return inspect.getmodule(inspect.stack()[frame][0])\n"
    "import ttdesign.models.systems\n"
    "c._get_module_from_stack = s._get_module_from_stack = stack\n"
    "import ttdesign.analysis.rate_stability"
)


def _seconds(argv: list[str], rounds: int, cwd: Path, env: dict[str, str] | None = None) -> float:
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        done = subprocess.run(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False, env=env)
        best = min(best, time.perf_counter() - start)
        if done.returncode not in (0, 1):
            raise SystemExit(f"{argv}: exit {done.returncode}")
    return best


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--skip-slow", action="store_true", help="leave out the report and the synthesis")
    args = parser.parse_args()
    python = [sys.executable]
    tt = [sys.executable, "-c", "import sys; from ttdesign.cli import main; sys.exit(main(sys.argv[1:]))"]
    print(f"CPUs: {available_cpus()}; load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        interpreter = _seconds([*python, "-c", "pass"], ROUNDS, root)
        eager = _seconds([*python, "-c", EAGER], ROUNDS, root)
        print(f"{'baseline: the interpreter':44s} {interpreter:7.2f} s")
        print(f"{'baseline: the former eager imports':44s} {eager:7.2f} s")
        stack = _seconds([*python, "-c", RATE_IMPORT_STACK], ROUNDS, root)
        rate = _seconds([*python, "-c", RATE_IMPORT], ROUNDS, root)
        print(f"{'baseline: rate analysis import, inspect.stack':44s} {stack:7.2f} s")
        print(f"{'rate analysis import, one frame':44s} {rate:7.2f} s   {rate / stack:6.2f} x inspect.stack's")
        rows = [
            ("ttdesign --help", ["--help"], ROUNDS),
            ("ttdesign pointing", ["pointing"], ROUNDS),
            ("ttdesign check --no-tune", ["check", "--no-tune"], 1),
            ("ttdesign check (tuning included)", ["check"], 1),
            ("ttdesign tune --json (three axes)", ["tune", "--json", "--quiet"], 1),
            ("ttdesign sweep (closed form, 75 points)", ["sweep", "--out", "sweep"], 1),
        ]
        if not args.skip_slow:
            rows += [
                ("ttdesign report --no-cache", ["report", "--no-cache", "--quiet", "--out", "report"], 1),
                ("ttdesign synthesize", ["synthesize", "--quiet", "--out", "synthesis"], 1),
            ]
        measured = {}
        for label, argv, rounds in rows:
            seconds = measured[argv[0]] = _seconds([*tt, *argv], rounds, root)
            print(f"{label:44s} {seconds:7.2f} s   {seconds / eager:6.2f} x the eager imports")
        if not args.skip_slow:
            # The report as before its workers' BLAS threads were set: OpenBLAS's own default, a
            # thread per CPU in every worker (an environment that sets the count is inherited).
            threads = {name: str(available_cpus()) for name in THREAD_VARIABLES}
            argv = ["report", "--no-cache", "--quiet", "--out", "report-threads"]
            before = _seconds([*tt, *argv], 1, root, {**os.environ, **threads})
            ratio = before / measured["report"]
            print(f"{'baseline: report, a BLAS thread per CPU':44s} {before:7.2f} s   {ratio:6.2f} x the report's")


if __name__ == "__main__":
    main()
