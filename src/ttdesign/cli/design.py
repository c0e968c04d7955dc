"""``ttdesign design show``: the effective design as TOML."""

from __future__ import annotations

import argparse

from ttdesign.cli.common import design_of
from ttdesign.design import design_to_dict, to_toml

__all__ = ["cmd_design_show"]


def cmd_design_show(args: argparse.Namespace) -> int:
    print(to_toml(design_to_dict(design_of(args))), end="")
    return 0
