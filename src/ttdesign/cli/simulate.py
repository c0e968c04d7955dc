"""``ttdesign simulate``: all three axes in rate mode, the signals and a plot."""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from ttdesign.analysis.simulate import simulate
from ttdesign.cli.common import design_of, duration, rate_arg, seed
from ttdesign.report.outputs import check_output_folder
from ttdesign.report.pipeline import write_simulation

__all__ = ["cmd_simulate"]


def cmd_simulate(args: argparse.Namespace) -> int:
    design = design_of(args)
    rate = rate_arg(design, args.rate)
    seconds = duration(design, args.duration, 3600.0)
    noise_seed = seed(args.seed)
    out = check_output_folder(args.out, "--out")
    with tqdm(total=seconds, unit="s sim", disable=args.quiet, file=sys.stderr) as bar:
        result = simulate(design, [rate] * 3, seconds, seed=noise_seed, progress=bar.update)
    write_simulation(result, out)
    print(f"wrote {args.out}/signals.npz, signals.csv, simulation.png (seed {result.seed})")
    return 0
