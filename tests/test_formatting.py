"""The report's one number formatter: each string read back against the number it stands for
(an independent parse), margins at the requirement's precision, units in the headers."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ttdesign.report.formatting import against, format_table, header, margin, number, precision, prose, requirement
from ttdesign.report.tables import Table

_DIGITS = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")


def _read(text: str) -> float:
    """The number a report string says (``6.02×10⁻⁵``, ``0.0174``, ``∞``)."""
    if text in ("∞", "-∞"):
        return math.copysign(math.inf, -1.0 if text.startswith("-") else 1.0)
    if "×10" in text:
        mantissa, exponent = text.split("×10")
        return float(mantissa) * 10.0 ** int(exponent.translate(_DIGITS))
    return float(text)


finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e30, max_value=1e30)


@given(finite)
def test_a_number_reads_back_to_four_significant_digits(x):
    text = number(x)
    assert "e" not in text.lower()
    assert _read(text) == pytest.approx(x, rel=5e-4, abs=1e-300)


@given(st.floats(min_value=1e-4, max_value=9.99e5))
def test_fixed_notation_between_a_ten_thousandth_and_a_million(x):
    assert "×" not in number(x)


def test_special_values():
    assert number(math.inf) == "∞" and number(-math.inf) == "-∞" and number(math.nan) == ""
    assert number(0.0) == "0" and number(-0.0) == "0"
    assert number(9.99996) == "10"  # rounding carries into the next decade
    assert number(2.6884966957831095e-08) == "2.688×10⁻⁸"


@given(
    st.sampled_from([0.1, 1.0, 0.001, 0.01, 200.0, 12.0, 3e-06, 5e-05]),
    st.floats(min_value=-0.9, max_value=0.9),
)
def test_a_margin_reads_back_within_half_its_last_digit(required, share):
    """At least the requirement's decimals, two significant digits where finer; the value it
    reads back to is the margin rounded at the last printed digit."""
    value = required * share
    text = margin(value, f"<= {required:g}")
    back = _read(text)
    last = text.split("×")[0].partition(".")[2]
    decimals = len(last) - (int(text.split("×10")[1].translate(_DIGITS)) if "×10" in text else 0)
    tolerance = 0.5 * 10.0**-decimals + 1e-12 * required
    assert abs(back - value) <= tolerance or abs(value) <= 1e-9 * required
    assert decimals >= precision(f"{required:g}") or "×10" in text or text == "0"


def test_round_off_margins_read_zero():
    """12 in less the float round-off of 12 in (the test package cube line) is no margin."""
    assert margin(11.999999999999998 - 12.0, ">= 12") == "0"
    assert margin(-1.7763568394002505e-15, "<= 1") == "0"
    assert margin(-3e-4, "<= 0.001") == "-0.0003"
    assert margin(0.1 - 0.0847395, "<= 0.1") == "0.015"


def test_a_failing_value_never_reads_as_its_requirement():
    assert against(0.0100045, "<= 0.01") == "0.010004"
    assert _read(against(0.0100045, "<= 0.01")) > 0.01
    assert against(11.9999, ">= 12") != "12"
    assert against(0.0847, "<= 0.1") == "0.0847"  # a pass keeps the usual digits


def test_requirement_cells():
    assert requirement("<= 0.1") == "≤ 0.1" and requirement(">= 200") == "≥ 200"
    assert requirement("<= 3e-06") == "≤ 3×10⁻⁶"
    assert precision("<= 0.001") == 3 and precision(200.0) == 0 and precision("<= 3e-06") == 6


@pytest.mark.parametrize(
    ("column", "expected"),
    [
        ("interval_1deg_ppm", "interval 1-deg (ppm)"),
        ("worst_rate_dps", "worst rate (deg/s)"),
        ("peak_torque_ftlb", "peak torque (ft-lb)"),
        ("stiffness_lb_per_in", "stiffness (lb/in)"),
        ("noise_arcsec_rms", "noise (arcsec rms)"),
        ("requirement", "requirement"),
    ],
)
def test_headers_carry_the_unit(column, expected):
    assert header(column) == expected


def test_one_si_prefix_per_column_and_round_off_zeros():
    table = Table("t", "t", ["period_s", "error_arcsec"], [[0.002, 1.0], [0.0005, 1e-15]])
    formatted = format_table(table)
    assert formatted.headers == ("period (ms)", "error (arcsec)")
    assert [[c.text for c in row] for row in formatted.rows] == [["2", "1"], ["0.5", "0"]]


def test_machine_notation_in_words_is_rewritten_and_reads_back():
    text = prose("jitter 7.24e-08 arcsec, bound 1e+14, stiff (10e6 lb/in); fig5_1e3.csv and v1.2e3x stay")
    assert text == "jitter 7.24×10⁻⁸ arcsec, bound 1×10¹⁴, stiff (10×10⁶ lb/in); fig5_1e3.csv and v1.2e3x stay"
    assert _read("7.24×10⁻⁸") == pytest.approx(7.24e-08, rel=1e-12)
