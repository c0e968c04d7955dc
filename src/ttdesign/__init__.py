"""ttdesign: design and analysis of high-accuracy three-axis test tables.

Models of the design study's pointing error (Eq. 1-4), rate stability (Eq. 5-9) and components
(Eq. 10), driven by a TOML design file (:mod:`ttdesign.design`). SI units inside; conversions
to arcsec, deg/s, ft-lb and the like only in :mod:`ttdesign.design.units`.
"""

__version__ = "0.1.0"
