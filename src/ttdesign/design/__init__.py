"""The design: every number the models use, read from a TOML design file, validated, in SI.

:mod:`ttdesign.design.units` converts at the edges, :mod:`ttdesign.design.schema` declares
the typed fields (file key, unit, range), :mod:`ttdesign.design.config` holds the sections and
the loader, :mod:`ttdesign.design.paper` the paper's reference values. Nothing in this package
imports the models.
"""

from ttdesign.design import config, units
from ttdesign.design.config import *  # noqa: F403 (the package is its config module's names, and units)

__all__ = ["units", *config.__all__]  # pyright: ignore[reportUnsupportedDunderAll]
