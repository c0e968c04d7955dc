"""``ttdesign pointing``: the certified worst-case pointing error (Eq. 1-4)."""

from __future__ import annotations

import argparse

from ttdesign.analysis.pointing import design_worst_case
from ttdesign.cli.common import design_of, print_json, print_lines
from ttdesign.design import units
from ttdesign.report.console import pointing_lines
from ttdesign.report.pointing_tables import summary

__all__ = ["cmd_pointing"]


def cmd_pointing(args: argparse.Namespace) -> int:
    extra = []
    for flag, key in (
        ("encoder", "encoder_arcsec"),
        ("orthogonality", "orthogonality_arcsec"),
        ("wobble", "wobble_arcsec"),
    ):
        value = getattr(args, flag)
        if value is not None:
            extra.append(f"pointing.{key}={value}")
    design = design_of(args, extra)
    wc, errors, conv = design_worst_case(design)
    result = summary(wc, errors, conv, design.pointing.goal, design.pointing.certificate_gap)
    if args.json:
        print_json(result)
    else:
        print_lines(pointing_lines(result, design.name, conv.name, design.pointing.goal / units.ARCSEC))
    return 0
