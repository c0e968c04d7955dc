"""``ttdesign sweep``: Fig. 6, by the closed form or by simulation (checkpointed, distributed)."""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from ttdesign.analysis.rate_stability import sweep_rates
from ttdesign.analysis.simulated_sweep import RUNS, SEGMENT_TICKS, SweepSpec
from ttdesign.cli.common import AXIS_CHOICES, UsageError, design_of, sweep_rates_arg
from ttdesign.cli.scheduler import scheduler_arg
from ttdesign.design import Design
from ttdesign.report.outputs import check_output_folder
from ttdesign.report.simulated_sweep import SweepFolderError, write_simulated_sweep
from ttdesign.report.writer import write_sweep

__all__ = ["cmd_sweep"]

#: ``sweep`` options that only the simulated sweep takes, and their defaults.
SIMULATE_ONLY = {"axis": None, "rates": None, "precision": None, "seed": None, "workers": None, "scheduler": None,
                 "resume": False, "runs": None, "segment_s": None}  # fmt: skip


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.method == "simulate":
        return _sweep_simulate(args)
    for name, default in SIMULATE_ONLY.items():
        if getattr(args, name) != default:
            raise UsageError(f"--{name.replace('_', '-')}: only with --method simulate")
    design = design_of(args)
    out = check_output_folder(args.out, "--out")
    write_sweep(design, out)
    print(f"wrote {args.out}/fig6_sweep.csv, fig6.png")
    return 0


def _sweep_spec(args: argparse.Namespace, design: Design) -> SweepSpec:
    precision = 0.05 if args.precision is None else args.precision
    if not 0.0 < precision <= 0.5:
        raise UsageError(f"--precision: got {precision:g}; allowed: > 0 and <= 0.5 (relative standard error)")
    seed = design.simulation.seed if args.seed is None else args.seed
    if seed < 0:
        raise UsageError(f"--seed: got {seed}; allowed: an integer >= 0")
    runs = RUNS if args.runs is None else args.runs
    if not 2 <= runs <= 1000:
        raise UsageError(f"--runs: got {runs}; allowed: 2 to 1000")
    period = design.simulation.servo_period
    ticks = SEGMENT_TICKS if args.segment_s is None else round(args.segment_s / period)
    if not (args.segment_s is None or (args.segment_s > 0 and 1 <= ticks <= 2**24)):
        raise UsageError(f"--segment-s: got {args.segment_s:g}; allowed: > 0 and <= {2**24 * period:g} s")
    axes = tuple(AXIS_CHOICES.index(a) for a in dict.fromkeys(args.axis or AXIS_CHOICES))
    rates = sweep_rates_arg(design, args.rates) or tuple(float(r) for r in sweep_rates(design))
    return SweepSpec(axes, rates, precision, seed, runs, ticks)


def _sweep_simulate(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers: got {args.workers}; allowed: an integer >= 1")
    design = design_of(args)
    spec = _sweep_spec(args, design)
    scheduler = scheduler_arg(args.scheduler)
    with tqdm(unit="segment", disable=args.quiet, file=sys.stderr) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.n = done
            bar.refresh()

        try:
            out, results = write_simulated_sweep(design, spec, args.out, args.resume, scheduler, args.workers, progress)
        except SweepFolderError as exc:
            raise UsageError(str(exc)) from None
    disagree = [r for r in results if not r.agrees]
    print(
        f"wrote {out}/simulated_sweep.csv, simulated_sweep.png: {len(results)} points,"
        f" {len(disagree)} outside the 95% interval of the closed form"
    )
    return 0
