"""``ttdesign calibrate``: the Inductosyn's Eq. 10 calibration, the encoder's head averaging."""

from __future__ import annotations

import argparse

from ttdesign.cli.common import design_of, seed
from ttdesign.report.calibration_tables import encoder_table, inductosyn_table

__all__ = ["cmd_calibrate"]


def cmd_calibrate(args: argparse.Namespace) -> int:
    design = design_of(args)
    noise_seed = seed(args.seed)
    assert noise_seed is not None  # the option has a default
    studies = {
        "inductosyn": lambda: inductosyn_table(design, seed=noise_seed),
        "encoder": lambda: encoder_table(design),
    }
    table = studies[args.sensor]()
    print(table.to_markdown(), end="")
    return 0
