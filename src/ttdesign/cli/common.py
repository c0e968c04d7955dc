"""What every command shares: the exit codes, the one-line error, and the readers of
command-line values, each checked like a design value (the schema's ranges and messages).
Imports only the design layer and the light output modules."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from typing import Any

from ttdesign.design import Design, DesignError, load_design, parse_override, units
from ttdesign.design.config import SimulationSection
from ttdesign.design.files import MAX_TEXT
from ttdesign.design.schema import read_value, spec, spec_of
from ttdesign.report.strict_json import json_text

__all__ = [
    "AXIS_CHOICES",
    "EXIT_BAD_INPUT",
    "EXIT_GOAL_NOT_MET",
    "EXIT_INTERRUPTED",
    "MAX_WORKERS",
    "MIN_SERVO_PERIODS",
    "STRUCTURES",
    "UsageError",
    "count",
    "design_of",
    "duration",
    "fail",
    "nonempty",
    "option",
    "print_json",
    "print_lines",
    "rate_arg",
    "seed",
    "sweep_rates_arg",
]

EXIT_GOAL_NOT_MET = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
#: Shortest simulated time, in servo periods (simulation.servo_period_s).
MIN_SERVO_PERIODS = 10
AXIS_CHOICES = ("outer", "middle", "inner")
#: ``--structure``: the loops ``tune`` designs and a ``synthesize`` candidate may fly (the
#: synthesis's own :data:`ttdesign.optimization.synthesis.STRUCTURES`; this module imports no model).
STRUCTURES = ("cascade", "youla")
#: The most worker processes any command starts (``--workers``).
MAX_WORKERS = 256


class UsageError(ValueError):
    """A command-line value outside its allowed range."""


def _one_line(message: str) -> str:
    """``message`` with every character that would break or hide the line (newlines, the
    other separators ``str.splitlines`` honours, controls) written as its escape."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in message)


def fail(code: int, message: str) -> int:
    """Print ``ttdesign: <message>`` as one line on stderr; return ``code``.

    Parameters
    ----------
    code : int
        Exit status.
    message : str
        The message.

    Returns
    -------
    int
        ``code``.
    """
    print(f"ttdesign: {_one_line(message)}", file=sys.stderr)
    return code


def design_of(args: argparse.Namespace, extra: Sequence[str] = ()) -> Design:
    """The effective design: the default, then ``--design``, then ``--set`` (and ``extra``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    extra : Sequence[str]
        More ``key=value`` overrides.

    Returns
    -------
    Design
        The design.
    """
    return load_design(args.design, [*args.overrides, *extra])


def option(flag: str, text: str | None, field_spec) -> Any:
    """A command-line value read like a design value (TOML number, or a string with its own
    unit) and checked against ``field_spec``: SI value, or a DesignError naming ``flag``.

    Parameters
    ----------
    flag : str
        The option, for the message.
    text : str | None
        Its text, or None.
    field_spec : ttdesign.design.schema._Spec
        The spec it is checked against (:func:`~ttdesign.design.schema.spec`).

    Returns
    -------
    Any
        The value (SI), or None when not given.
    """
    if text is None:
        return None
    if len(text) > MAX_TEXT:
        raise UsageError(f"{flag}: got a text of {len(text)} characters; allowed: {field_spec.range_text()}")
    _, raw = parse_override(f"{flag}={text}")  # errors of the text's shape name the flag too
    return read_value(raw, flag, field_spec)


def seed(text: str | None) -> int | None:
    """``--seed``: an integer in the range of ``simulation.seed``.

    Parameters
    ----------
    text : str | None
        The option's text, or None.

    Returns
    -------
    int | None
        The seed, or None when not given.
    """
    seed_spec = dataclasses.replace(spec_of(SimulationSection, "seed"), note="the range of simulation.seed")
    return option("--seed", text, seed_spec)


def count(flag: str, text: str | None, lo: int, hi: int) -> int | None:
    """An integer option in ``[lo, hi]``.

    Parameters
    ----------
    flag : str
        The option, for the message.
    text : str | None
        Its text, or None.
    lo : int
        Smallest allowed.
    hi : int
        Largest allowed.

    Returns
    -------
    int | None
        The integer, or None when not given.
    """
    return option(flag, text, spec("integer", flag, lo=lo, hi=hi))


def duration(design: Design, text: str, hi: float) -> float:
    """A simulated time (s): at least MIN_SERVO_PERIODS servo periods, at most ``hi``.

    Parameters
    ----------
    design : Design
        The design (its servo period).
    text : str
        The option's text.
    hi : float
        Largest allowed (s).

    Returns
    -------
    float
        The time (s).
    """
    lo = MIN_SERVO_PERIODS * design.simulation.servo_period
    note = f"at least {MIN_SERVO_PERIODS} servo periods of simulation.servo_period_s"
    return option("--duration", text, spec("quantity", "--duration", "s", lo, hi, note=note))


def nonempty(flag: str, text: str | None) -> str | None:
    """``text`` unless it is empty or blank (a UsageError naming ``flag``).

    Parameters
    ----------
    flag : str
        The option, for the message.
    text : str | None
        Its text, or None.

    Returns
    -------
    str | None
        ``text``.
    """
    if text is not None and not text.strip():
        raise UsageError(f"{flag}: empty; give a value")
    return text


def print_json(data: Any) -> None:
    """``data`` as strict JSON on stdout.

    Parameters
    ----------
    data : Any
        Plain data.
    """
    print(json_text(data), end="")


def print_lines(lines: Sequence[str]) -> None:
    """Print each line on stdout.

    Parameters
    ----------
    lines : Sequence[str]
        The lines.
    """
    for line in lines:
        print(line)


def rate_arg(design: Design, text: str) -> float:
    """A commanded rate from the command line (deg/s, or a string with its own unit), checked
    against the design's rate range; rad/s.

    Parameters
    ----------
    design : Design
        The design (its rate range).
    text : str
        The option's text.

    Returns
    -------
    float
        Rate (rad/s).
    """

    try:
        rate = option("--rate", text, spec("quantity", "--rate", "deg/s", None, None))
    except DesignError:  # not a number (or a wrong unit): the message gives the range
        rate = float("nan")
    lo, hi = design.rate_test.rate_min, design.rate_test.rate_max
    if not (lo <= abs(rate) <= hi):
        raise UsageError(
            f"--rate: got {text}; allowed: +-{lo / units.DEG:g} to {hi / units.DEG:g} deg/s (rate_test.rate_min_dps,"
            " rate_test.rate_max_dps), not zero"
        )
    return rate


def sweep_rates_arg(design: Design, text: str | None) -> tuple[float, ...] | None:
    """``--rates`` (deg/s, comma-separated) in rad/s, each within the rate range; None when
    not given (the caller takes the Fig. 6 sweep's rates).

    Parameters
    ----------
    design : Design
        The design (its rate range).
    text : str | None
        The option's text, or None.

    Returns
    -------
    tuple[float, ...] | None
        Rates (rad/s), or None.
    """

    if text is None:
        return None
    t = design.rate_test
    allowed = f"allowed: numbers whose magnitude is {t.rate_min / units.DEG:g} to {t.rate_max / units.DEG:g} deg/s"
    rates = []
    for item in text.split(","):
        try:
            value = float(item)
        except ValueError:
            raise UsageError(f"--rates: got {item.strip()!r}; {allowed}, comma-separated") from None
        if not (t.rate_min <= abs(value) * units.DEG <= t.rate_max):  # also refuses nan and inf
            raise UsageError(f"--rates: got {value:g} deg/s; {allowed}")
        rates.append(value * units.DEG)
    return tuple(rates)
