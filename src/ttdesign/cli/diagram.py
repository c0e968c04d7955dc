"""``ttdesign diagram``: the whole Drake Diagram as SVG."""

from __future__ import annotations

import argparse

from ttdesign.analysis.simulate import rate_commands
from ttdesign.cli.common import count, design_of
from ttdesign.models.diagram import build_table_diagram
from ttdesign.models.params import table_model
from ttdesign.report.outputs import check_output_file
from ttdesign.report.pipeline import DIAGRAM_MARK, write_diagram_svg

__all__ = ["cmd_diagram"]


def cmd_diagram(args: argparse.Namespace) -> int:
    design = design_of(args)
    depth = count("--depth", args.depth, 0, 100)
    assert depth is not None  # the option has a default
    path = check_output_file(args.svg, "--svg", DIAGRAM_MARK)
    table = build_table_diagram(table_model(design), rate_commands(design, [0.0, 0.0, 0.0]), "simulate")
    print(f"wrote {write_diagram_svg(table.diagram, path, max_depth=depth)}")
    return 0
