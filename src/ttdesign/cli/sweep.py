"""``ttdesign sweep``: Fig. 6, by the closed form or by simulation (checkpointed, distributed)."""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from ttdesign.analysis.rate_stability import check_servo_stable, sweep_rates
from ttdesign.analysis.simulated_sweep import RUNS, SEGMENT_TICKS, SweepSpec
from ttdesign.cli.common import AXIS_CHOICES, MAX_WORKERS, UsageError, count, design_of, option, seed, sweep_rates_arg
from ttdesign.cli.scheduler import scheduler_arg
from ttdesign.design import Design
from ttdesign.design.schema import spec
from ttdesign.report.outputs import check_output_folder, check_writable
from ttdesign.report.pipeline import write_sweep
from ttdesign.report.simulated_sweep import SweepFolderError, write_simulated_sweep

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


#: The finest relative precision a point may be asked for (it needs 1 / (2 P^2) samples).
FINEST_PRECISION = 1e-3


def _sweep_spec(args: argparse.Namespace, design: Design) -> SweepSpec:
    precision_spec = spec("quantity", "--precision", "1", FINEST_PRECISION, 0.5, note="relative standard error")
    precision = option("--precision", args.precision, precision_spec)
    noise_seed = seed(args.seed)
    runs = count("--runs", args.runs, 1, 1000)
    period = design.simulation.servo_period
    segment_spec = spec("quantity", "--segment-s", "s", period, 2**24 * period, note="whole servo periods")
    segment = option("--segment-s", args.segment_s, segment_spec)
    axes = tuple(AXIS_CHOICES.index(a) for a in dict.fromkeys(args.axis or AXIS_CHOICES))
    rates = sweep_rates_arg(design, args.rates) or tuple(float(r) for r in sweep_rates(design))
    return SweepSpec(
        axes,
        rates,
        0.05 if precision is None else precision,
        design.simulation.seed if noise_seed is None else noise_seed,
        RUNS if runs is None else runs,
        SEGMENT_TICKS if segment is None else round(segment / period),
    )


def _sweep_simulate(args: argparse.Namespace) -> int:
    design = design_of(args)
    workers = count("--workers", args.workers, 1, MAX_WORKERS)
    spec = _sweep_spec(args, design)
    scheduler = scheduler_arg(args.scheduler)
    check_writable(args.out, "--out")
    check_servo_stable(design, spec.axes, spec.rates)  # before the folder: a diverging loop has no statistic
    with tqdm(unit="segment", disable=args.quiet, file=sys.stderr) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.n = done
            bar.refresh()

        try:
            out, results = write_simulated_sweep(design, spec, args.out, args.resume, scheduler, workers, progress)
        except SweepFolderError as exc:
            raise UsageError(str(exc)) from None
    disagree = [r for r in results if not r.agrees]
    print(
        f"wrote {out}/simulated_sweep.csv, simulated_sweep.png: {len(results)} points,"
        f" {len(disagree)} outside the 95% interval of the closed form"
    )
    return 0
