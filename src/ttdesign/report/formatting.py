"""The one number formatter of the report: every table cell and every number of the summary,
in Markdown and HTML alike (both render the strings made here).

Rules (docs/report.md, "Numbers"):

- Numbers to 4 significant digits (trailing zeros dropped); fixed notation from 0.0001 up to a
  million, otherwise ``6.02×10⁻⁵``. A column in an SI unit (s, Hz, m, N m, W) whose values are
  all below 1 or all 1000 and above takes one SI prefix for the whole column (``ms``, ``kHz``).
- A value below 1e-12 of its column's largest magnitude is the round-off of a zero: ``0``.
- A compliance margin is rounded at the requirement's precision (the decimals it is written
  with), to two significant digits where that is finer, in :func:`number`'s notation (one rule
  for the whole column); a margin within 1e-9 of the
  requirement is round-off and shows as ``0`` (no ``-1.8e-15``). A prediction that fails its
  requirement never shows as the requirement itself: it gets the digits that tell them apart.
- Headers name the quantity in words and its unit in parentheses, from the machine column
  name: ``interval_1deg_ppm`` -> ``interval 1-deg (ppm)``.

CSV files keep full machine precision (``repr`` of each float) and the machine column names;
only the rendered report reads like this.
"""

from __future__ import annotations

import dataclasses
import decimal
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "Cell",
    "FormattedTable",
    "SIGNIFICANT",
    "against",
    "format_table",
    "header",
    "margin",
    "number",
    "precision",
    "prose",
    "requirement",
]

#: Significant digits of a number in the report.
SIGNIFICANT = 4
#: Fixed notation for magnitudes in [FIXED_LOW, FIXED_HIGH).
FIXED_LOW, FIXED_HIGH = 1e-4, 1e6
#: Below this fraction of its column's largest magnitude a value is the round-off of a zero.
ZERO_FRACTION = 1e-12
#: A margin within this fraction of the requirement is round-off.
MARGIN_NOISE = 1e-9

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


@dataclasses.dataclass(frozen=True)
class Cell:
    """A rendered cell: its text and its kind (``num``, ``text``, ``pass``, ``fail``)."""

    text: str
    kind: str = "text"


@dataclasses.dataclass(frozen=True)
class FormattedTable:
    """A table as the report shows it: headers and cells as strings, the same for Markdown
    and HTML."""

    name: str
    title: str
    headers: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]
    notes: tuple[str, ...]

    @property
    def wide(self) -> bool:
        """More columns than fit a page's width at the normal size."""
        return len(self.headers) > 9


def _strip(text: str) -> str:
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _exponent(x: float) -> int:
    return math.floor(math.log10(abs(x)))


def number(value: float, digits: int = SIGNIFICANT) -> str:
    """``value`` to ``digits`` significant digits, as an engineer writes it: ``0.0174``,
    ``6060``, ``6.02×10⁻⁵``; ``∞`` for infinity, an empty cell for NaN (no estimate)."""
    x = float(value)
    if math.isnan(x):
        return ""
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    if x == 0:
        return "0"
    rounded = float(f"{x:.{digits - 1}e}")  # the magnitude after rounding (9.9996 -> 10)
    if FIXED_LOW <= abs(rounded) < FIXED_HIGH:
        decimals = max(digits - 1 - _exponent(rounded), 0)
        return _strip(f"{rounded:.{decimals}f}")
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return f"{_strip(mantissa)}×10{str(int(exponent)).translate(_SUPERSCRIPT)}"


def _fixed(x: float, decimals: int) -> str:
    """``x`` with ``decimals`` decimals (notation as :func:`number`)."""
    if x != 0 and not FIXED_LOW <= abs(x) < FIXED_HIGH:
        digits = max(_exponent(x) + decimals + 1, 1)
        return number(x, digits)
    return _strip(f"{x:.{max(decimals, 0)}f}")


def precision(value: float | str) -> int:
    """The decimals ``value`` is written with (``0.001`` -> 3, ``200`` -> 0, ``3e-06`` -> 6):
    a requirement's precision."""
    text = value.split()[-1] if isinstance(value, str) else repr(float(value))
    exponent = decimal.Decimal(text).normalize().as_tuple().exponent
    return max(-int(exponent), 0)


def requirement(text: str) -> str:
    """A requirement cell ``<= 0.1`` as ``≤ 0.1`` (``3e-06`` as ``3×10⁻⁶``)."""
    parts = text.replace("<=", "≤").replace(">=", "≥").split()
    if parts and "e" in parts[-1]:
        mantissa, exponent = parts[-1].split("e")
        parts[-1] = f"{mantissa}×10{str(int(exponent)).translate(_SUPERSCRIPT)}"
    return " ".join(parts)


def _required(reference: float | str) -> tuple[float, str]:
    """The requirement's value and sense (``<=``, ``>=``, or ``""``) from its cell."""
    if isinstance(reference, str):
        parts = reference.split()
        return float(parts[-1]), parts[0] if len(parts) > 1 else ""
    return float(reference), ""


def margin(value: float, reference: float | str) -> str:
    """A margin at the precision of the requirement ``reference`` (a number or a cell such as
    ``<= 0.001``); two significant digits where the margin is finer than that; ``0`` for
    round-off."""
    x = float(value)
    if not math.isfinite(x):
        return number(x)
    required, _ = _required(reference)
    decimals = precision(reference)
    if abs(x) <= MARGIN_NOISE * max(abs(required), 10.0**-decimals):
        return "0"
    decimals = max(decimals, 1 - _exponent(x))
    # One notation for the whole column, :func:`number`'s: fixed from 0.0001 up (0.015, -0.0003),
    # else 8.8×10⁻⁵; not the requirement's own, which would mix 0.0000045 with 2×10⁻⁵.
    return _fixed(x, decimals)


def against(value: float, reference: float | str, digits: int = SIGNIFICANT) -> str:
    """A prediction to ``digits`` significant digits, or more where a failing value would
    read as the requirement itself (``0.0100045`` against ``<= 0.01`` is not ``0.01``)."""
    x = float(value)
    required, sense = _required(reference)
    text = number(x, digits)
    if not math.isfinite(x):
        return text
    fails = (sense == "<=" and x > required) or (sense == ">=" and x < required)
    if not fails or abs(x - required) <= MARGIN_NOISE * abs(required):
        return text
    while digits < 17 and float(text.replace("×10", "e").translate(_FROM_SUPERSCRIPT)) == required:
        digits += 1
        text = number(x, digits)
    return text


_FROM_SUPERSCRIPT = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")
#: A number in machine notation inside words (``7.24e-08``, ``1e+14``, ``10e6``).
_MACHINE = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)[eE]([+-]?\d+)(?![\w.])")


def prose(text: str) -> str:
    """``text`` (a note, a model's description) with every number in machine notation written
    as the report writes it: ``7.24e-08 arcsec`` -> ``7.24×10⁻⁸ arcsec``; the digits given
    are kept (the text's author chose them)."""
    return _MACHINE.sub(lambda m: f"{m.group(1)}×10{str(int(m.group(2))).translate(_SUPERSCRIPT)}", text)


# -- headers ------------------------------------------------------------------------------------

#: Unit tokens of the machine column names and how the report writes them.
UNITS = {
    "arcsec": "arcsec",
    "ppm": "ppm",
    "ppm2": "ppm²",
    "dps": "deg/s",
    "deg": "deg",
    "hz": "Hz",
    "s": "s",
    "db": "dB",
    "ftlb": "ft-lb",
    "inlb": "in-lb",
    "inoz": "in-oz",
    "lb": "lb",
    "in": "in",
    "uin": "µin",
    "kgm2": "kg m²",
    "percent": "%",
    "rpm": "rpm",
    "rad": "rad",
    "m": "m",
    "nm": "N m",
    "w": "W",
}
#: Units that take an SI prefix.
SI_UNITS = ("s", "Hz", "m", "N m", "W")
_PREFIXES = {-9: "n", -6: "µ", -3: "m", 3: "k", 6: "M", 9: "G"}
_NUMBER_UNIT = re.compile(r"^(\d+(?:\.\d+)?)(deg|dps|inlb|w|hz|s|ppm)$", re.IGNORECASE)
#: Words of the column names written as the paper writes them.
_WORDS = {"eq4": "Eq. 4", "eq6": "Eq. 6", "ci95": "95% interval"}


def _unit_at(tokens: list[str], i: int) -> tuple[str, int] | None:
    """The unit starting at token ``i`` (with ``_per_`` and ``_rms`` tails) and its length."""
    token = tokens[i].lower()
    if token not in UNITS or (i > 0 and re.fullmatch(r"\d+(\.\d+)?", tokens[i - 1])):
        return None
    unit, n = UNITS[token], 1
    if i + 2 < len(tokens) and tokens[i + 1] == "per":
        tail = tokens[i + 2].lower()
        unit, n = f"{unit}/{UNITS.get(tail, tail)}", 3
    if tokens[i + n : i + n + 1] == ["rms"]:
        unit, n = f"{unit} rms", n + 1
    return unit, n


def _words(tokens: Sequence[str]) -> str:
    out = []
    for i, token in enumerate(tokens):
        match = _NUMBER_UNIT.match(token)
        if match:
            unit = UNITS[match.group(2).lower()]
            out.append(f"{match.group(1)}{'-' if unit == 'deg' else ' '}{unit}")
        elif token.lower() in UNITS and i > 0 and re.fullmatch(r"\d+(\.\d+)?", tokens[i - 1]):
            out[-1] = f"{out[-1]} {UNITS[token.lower()]}"
        else:
            out.append(_WORDS.get(token.lower(), token))
    return " ".join(out)


def split_unit(column: str) -> tuple[str, str | None]:
    """A machine column name as words and its unit: ``worst_interval_ppm_o/m/i`` ->
    ``("worst interval o/m/i", "ppm")``."""
    tokens = column.split("_")
    for last in range(len(tokens) - 1, 0, -1):
        # A compound unit (lb_per_in) ending here starts at its first token.
        compound = last >= 2 and tokens[last - 1] == "per" and _unit_at(tokens, last - 2) is not None
        i = last - 2 if compound else last
        found = _unit_at(tokens, i)
        if found is not None:
            unit, n = found
            return _words(tokens[:i] + tokens[i + n :]), unit
    return _words(tokens), None


def header(column: str, prefix: str = "") -> str:
    """The report's header for ``column``: words, then the unit in parentheses."""
    words, unit = split_unit(column)
    return f"{words} ({prefix}{unit})" if unit else words


# -- tables -------------------------------------------------------------------------------------


def _si_scale(values: list[float], unit: str | None) -> tuple[str, float]:
    """One SI prefix for a whole column in an SI unit, where every value needs it."""
    if unit not in SI_UNITS:
        return "", 1.0
    finite = [abs(v) for v in values if math.isfinite(v) and v != 0]
    if not finite:
        return "", 1.0
    largest, smallest = max(finite), min(finite)
    if largest < 1.0:
        power = 3 * math.floor(math.log10(largest) / 3)
    elif smallest >= 1000.0:
        power = 3 * math.floor(math.log10(smallest) / 3)
    else:
        return "", 1.0
    power = min(max(power, -9), 9)
    return (_PREFIXES[power], 10.0**power) if power in _PREFIXES else ("", 1.0)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _cell(value: Any, spec: str | None, row: Mapping[str, Any], floor: float, scale: float) -> Cell:
    if isinstance(value, bool):
        return Cell("yes" if value else "no")
    if isinstance(value, str):
        if value in ("pass", "pass (at limit)", "FAIL"):  # a verdict (ttdesign.analysis.table10)
            return Cell(value, {"pass": "pass", "FAIL": "fail"}.get(value, "limit"))
        return Cell(requirement(value) if spec == "requirement" else prose(value))
    if isinstance(value, int):
        return Cell(str(value), "num")
    if not _is_number(value):
        return Cell(str(value))
    x = float(value)
    if spec and ":" in spec:
        kind, _, column = spec.partition(":")
        if kind == "margin":
            return Cell(margin(x, row[column]), "num")
        if kind == "against":
            return Cell(against(x, row[column]), "num")
        if kind == "sig":
            return Cell(number(x, int(column)), "num")
    if math.isfinite(x) and abs(x) < floor:
        return Cell("0", "num")
    return Cell(number(x / scale), "num")


def format_table(table: Any) -> FormattedTable:
    """The strings the report shows for ``table`` (a :class:`ttdesign.report.tables.Table`):
    headers with units, every cell by the rules above and the table's own ``formats``
    (column -> ``requirement``, ``margin:<column>``, ``against:<column>`` or ``sig:<n>``)."""
    columns = list(table.columns)
    formats: Mapping[str, str] = getattr(table, "formats", None) or {}
    headers, floors, scales = [], [], []
    for j, column in enumerate(columns):
        values = [float(r[j]) for r in table.rows if _is_number(r[j])]
        finite = [abs(v) for v in values if math.isfinite(v)]
        floors.append(ZERO_FRACTION * max(finite) if finite else 0.0)
        prefix, scale = _si_scale(values, split_unit(column)[1]) if column not in formats else ("", 1.0)
        scales.append(scale)
        headers.append(header(column, prefix))
    rows = []
    for row in table.rows:
        named = dict(zip(columns, row, strict=True))
        rows.append(
            tuple(
                _cell(v, formats.get(c), named, floors[j], scales[j])
                for j, (c, v) in enumerate(zip(columns, row, strict=True))
            )
        )
    notes = tuple(prose(note) for note in table.notes)
    return FormattedTable(table.name, prose(table.title), tuple(headers), tuple(rows), notes)
