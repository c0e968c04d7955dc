"""Unit conversion at the edges of ttdesign.

Everything inside the models is SI (rad, s, N m, kg, m). The paper and its users speak in
arcsec, deg/s, ft-lb, in-lb, in-oz, lb and in; those units appear only in design files, on the
command line, in tables and in plots, and every conversion goes through this module.

A quantity in a design file may be a bare number (then it is in the unit its key names, for
example ``wobble_arcsec``) or a string ``"<number> <unit>"`` in any unit of the same dimension
(``"0.1 urad"``); :func:`parse_quantity` turns either into SI and rejects a wrong dimension.
"""

from __future__ import annotations

import math
import re
from typing import Any

__all__ = [
    "ppm",
    "ARCSEC",
    "DEG",
    "FT_LB",
    "G0",
    "INCH",
    "IN_LB",
    "IN_OZ",
    "LB",
    "LB_PER_IN",
    "PPM",
    "UNITS",
    "UnitError",
    "dimension_of",
    "from_si",
    "parse_quantity",
    "to_si",
]

#: One second of arc in rad.
ARCSEC = math.pi / (180.0 * 3600.0)
#: One degree in rad.
DEG = math.pi / 180.0
#: One foot-pound (torque) in N m.
FT_LB = 1.3558179483314004
#: One inch-pound (torque) in N m.
IN_LB = FT_LB / 12.0
#: One inch-ounce (torque) in N m.
IN_OZ = IN_LB / 16.0
#: One pound (mass) in kg.
LB = 0.45359237
#: One inch in m.
INCH = 0.0254
#: One pound-force per inch (stiffness) in N/m.
LB_PER_IN = 4.4482216152605 / INCH
#: One part per million (fraction).
PPM = 1e-6
#: One revolution per minute, in rad/s.
RPM = 2.0 * math.pi / 60.0
#: Standard gravity, m/s^2.
G0 = 9.80665

# unit name -> (dimension, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    # angle
    "rad": ("angle", 1.0),
    "mrad": ("angle", 1e-3),
    "urad": ("angle", 1e-6),
    "deg": ("angle", DEG),
    "arcmin": ("angle", DEG / 60.0),
    "arcsec": ("angle", ARCSEC),
    "mas": ("angle", ARCSEC * 1e-3),
    # angular rate
    "rad/s": ("rate", 1.0),
    "deg/s": ("rate", DEG),
    "arcsec/s": ("rate", ARCSEC),
    "rpm": ("rate", 2.0 * math.pi / 60.0),
    # angular acceleration
    "rad/s^2": ("acceleration", 1.0),
    "deg/s^2": ("acceleration", DEG),
    # torque
    "N m": ("torque", 1.0),
    "N*m": ("torque", 1.0),
    "Nm": ("torque", 1.0),
    "mN m": ("torque", 1e-3),
    "ft-lb": ("torque", FT_LB),
    "in-lb": ("torque", IN_LB),
    "in-oz": ("torque", IN_OZ),
    # torque per angle (a loop's gain from an angle to a torque)
    "N m/rad": ("torque per angle", 1.0),
    # angle per torque (a loop's response from a torque to an angle)
    "rad/N m": ("angle per torque", 1.0),
    # torque per rate (viscous friction)
    "N m s/rad": ("damping", 1.0),
    "in-lb/(rad/s)": ("damping", IN_LB),
    "ft-lb/(rad/s)": ("damping", FT_LB),
    # mass
    "kg": ("mass", 1.0),
    "g": ("mass", 1e-3),
    "lb": ("mass", LB),
    # length
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "um": ("length", 1e-6),
    "in": ("length", INCH),
    "uin": ("length", INCH * 1e-6),
    # stiffness
    "N/m": ("stiffness", 1.0),
    "lb/in": ("stiffness", LB_PER_IN),
    # density
    "kg/m^3": ("density", 1.0),
    "g/cm^3": ("density", 1000.0),
    "lb/in^3": ("density", LB / INCH**3),
    # time and frequency
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "us": ("time", 1e-6),
    "Hz": ("frequency", 1.0),
    "kHz": ("frequency", 1e3),
    # fraction
    "1": ("fraction", 1.0),
    "ppm": ("fraction", PPM),
    "%": ("fraction", 1e-2),
    # torque per unbalance arm, lines etc. stay dimensionless counts
    "count": ("count", 1.0),
}


class UnitError(ValueError):
    """A quantity could not be read or has the wrong dimension."""


def ppm(fraction: Any) -> Any:
    """A dimensionless ``fraction`` (a float or an array) in parts per million, the edge unit of
    rate stability: times 1e6, exact, so the ppm of a fraction is the same number everywhere.

    Parameters
    ----------
    fraction : float or numpy.ndarray
        A dimensionless fraction (a rate error over the rate, say).

    Returns
    -------
    float or numpy.ndarray
        The same in ppm, as ``fraction``.
    """
    return fraction * 1e6


def dimension_of(unit: str) -> str:
    """The dimension name of ``unit`` (``"angle"``, ``"torque"``, ...).

    Parameters
    ----------
    unit : str
        A unit name of ``UNITS`` (``"arcsec"``).

    Returns
    -------
    str
        Its dimension.

    Raises
    ------
    UnitError
        If the unit is unknown.
    """
    try:
        return UNITS[unit][0]
    except KeyError as exc:
        raise UnitError(f"unknown unit {unit!r}") from exc


def to_si(value: float, unit: str) -> float:
    """Convert ``value`` given in ``unit`` to SI.

    Parameters
    ----------
    value : float
        The value in ``unit``.
    unit : str
        A unit name of ``UNITS``.

    Returns
    -------
    float
        The value in SI.
    """
    return float(value) * UNITS[unit][1]


def from_si(value: float, unit: str) -> float:
    """Convert an SI ``value`` to ``unit``.

    Parameters
    ----------
    value : float
        The value in SI.
    unit : str
        A unit name of ``UNITS``.

    Returns
    -------
    float
        The value in ``unit``.
    """
    return float(value) / UNITS[unit][1]


#: The number at the start of a quantity string (matched at one place: linear in the text, no
#: backtracking over what follows; the rest, stripped, is the unit).
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?nan|[-+]?inf")


def _shown(value: object, limit: int = 120) -> str:
    """``repr(value)``, cut to ``limit`` characters for an error line."""
    text = repr(value) if not isinstance(value, str) or len(value) <= limit else repr(value[:limit]) + "..."
    return text if len(text) <= limit + 5 else text[:limit] + "..."


def parse_quantity(value: object, unit: str) -> float:
    """Read a design-file value whose key is in ``unit``; return it in SI.

    ``value`` is a number (taken in ``unit``) or a string ``"<number> <unit>"`` whose unit has
    the same dimension as ``unit``.

    Parameters
    ----------
    value : object
        The file's value: a number in ``unit``, or a string with its own unit.
    unit : str
        The unit the key names (a unit of ``UNITS``).

    Returns
    -------
    float
        The value in SI.

    Raises
    ------
    UnitError
        If ``value`` is neither, or its unit is unknown or of another dimension.
    """
    if isinstance(value, bool):
        raise UnitError(f"expected a number in {unit}, got {_shown(value)}")
    if isinstance(value, (int, float)):
        return to_si(value, unit)
    if isinstance(value, str):
        text = value.strip()
        match = _NUMBER.match(text)
        if not match:
            raise UnitError(f"expected a number in {unit} or '<number> <unit>', got {_shown(value)}")
        number = float(match.group(0))
        given = text[match.end() :].strip() or unit
        if given not in UNITS:
            known = ", ".join(u for u, (d, _) in UNITS.items() if d == UNITS[unit][0])
            raise UnitError(f"unknown unit {_shown(given)} (use one of: {known})")
        if UNITS[given][0] != UNITS[unit][0]:
            raise UnitError(
                f"wrong unit {given!r} (a {UNITS[given][0]}); this value is a {UNITS[unit][0]} quantity such as {unit}"
            )
        return to_si(number, given)
    raise UnitError(f"expected a number in {unit}, got {_shown(value)}")
