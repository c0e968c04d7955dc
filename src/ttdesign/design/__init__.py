"""The design: every number the models use, read from a TOML design file, validated, in SI.

:mod:`ttdesign.design.units` converts at the edges, :mod:`ttdesign.design.schema` declares
the typed fields (file key, unit, range) and the tagged unions of the component slots,
:mod:`ttdesign.design.config` holds the sections (the slots' in
:mod:`~ttdesign.design.components`, the cost models' in :mod:`~ttdesign.design.costs`),
:mod:`ttdesign.design.files` reads and writes the file, :mod:`ttdesign.design.paper` holds
the paper's reference values. Nothing in this package imports the models.
"""

from ttdesign.design import config, files, units
from ttdesign.design.config import *  # noqa: F403 (the package is its sections' names, its file functions and units)
from ttdesign.design.files import *  # noqa: F403

__all__ = ["units", *config.__all__, *files.__all__]  # pyright: ignore[reportUnsupportedDunderAll]
