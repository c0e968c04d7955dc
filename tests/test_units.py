"""Units: conversion constants from their definitions, and quantity parsing."""

import math

import pytest

from ttdesign.design import units

# Definitions: 1 in = 0.0254 m exactly, 1 lbf = 0.45359237 kg x 9.80665 m/s^2 exactly.
LBF = 0.45359237 * 9.80665


def test_constants_from_definitions():
    assert units.ARCSEC == pytest.approx(math.radians(1.0 / 3600.0), rel=1e-15)
    assert units.FT_LB == pytest.approx(0.3048 * LBF, rel=1e-14)
    assert units.IN_LB == pytest.approx(0.0254 * LBF, rel=1e-14)
    assert units.IN_OZ == pytest.approx(0.0254 * LBF / 16.0, rel=1e-14)
    assert units.LB_PER_IN == pytest.approx(LBF / 0.0254, rel=1e-14)


@pytest.mark.parametrize(
    ("value", "unit", "expected"),
    [
        (1.0, "arcsec", units.ARCSEC),
        ("3600 arcsec", "deg", math.radians(1.0)),
        ("1 urad", "arcsec", 1e-6),
        ("12 in-lb", "ft-lb", units.FT_LB),
        ("16 in-oz", "in-lb", units.IN_LB),
        ("1e-6", "ppm", 1e-12),
        (2, "in", 0.0508),
    ],
)
def test_parse_quantity(value, unit, expected):
    assert units.parse_quantity(value, unit) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("1 ft-lb", "wrong unit 'ft-lb'"),
        ("1 parsec", "unknown unit"),
        ("abc", "expected a number"),
        (True, "expected"),
    ],
)
def test_parse_quantity_rejects(value, match):
    with pytest.raises(units.UnitError, match=match):
        units.parse_quantity(value, "arcsec")


def test_round_trip():
    for unit in ("arcsec", "deg/s", "ft-lb", "in-oz", "lb/in", "lb"):
        assert units.from_si(units.to_si(0.37, unit), unit) == pytest.approx(0.37, rel=1e-15)


def test_a_long_unit_string_is_read_in_linear_time():
    """The quantity reader matches the number once and strips the rest: 100 000 spaces before
    an unknown unit are refused at once (the earlier pattern backtracked: 1000 spaces took 5 s).
    Timed against reading the same text without the spaces, in the same process: a regular
    expression that backtracks is thousands of times slower, a linear one a few times."""
    import time

    def seconds(text: str) -> float:
        start = time.perf_counter()
        with pytest.raises(units.UnitError, match="unknown unit"):
            units.parse_quantity(text, "arcsec")
        return time.perf_counter() - start

    short = min(seconds("1 a") for _ in range(20))
    long = min(seconds("1" + " " * 100_000 + "a") for _ in range(3))
    assert long < max(2000 * short, 0.05)
