"""The fixes of failing Table 10 lines: the rate line's parts against the full closed form at
other values (an independent evaluation: the modified design analysed afresh), each fix at the
threshold (passing there, failing a little on the other side), the priced fix preferred."""

from __future__ import annotations

import math

import pytest

from ttdesign.analysis.table10 import RATE_LINE, Evaluator, compliance, requirement
from ttdesign.design import load_design, with_overrides
from ttdesign.optimization.fixes import _RateParts, fixes
from ttdesign.optimization.tuning import design_state


@pytest.fixture(scope="module")
def state():
    """The tuned design state (the report's), its evaluator, lines and fixes."""
    design, _ = design_state(load_design(), workers=1)
    ev = Evaluator(design)
    lines = compliance(design, ev)
    return design, ev, lines, fixes(design, lines, ev)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("sensor.inductosyn.drive_noise_arcsec_rms", 0.006),
        ("servo.unbalance_compensation_fraction", 0.97),
        ("motor.noise_ftlb_rms", 1e-5),
        ("rate_budget.phi1", 0.004),
        ("motor.ripple_compensation_residual", 0.3),
    ],
)
def test_the_rate_lines_parts_are_the_closed_form_at_other_values(state, key, value):
    """Scaling each source's share (or the unbalance's two paths) gives the same worst ppm as
    the moved design analysed afresh, to the closed form's summation roundoff."""
    design, ev, _, _ = state
    parts = _RateParts(ev)
    knob = next(k for k in requirement(RATE_LINE).knobs(design) if k.key == key)
    fresh = next(ln for ln in compliance(with_overrides(design, [f"{key}={value}"])) if ln.line == RATE_LINE)
    assert parts.value_of(knob)(value) == pytest.approx(fresh.predicted, rel=1e-9)


def _moved_line(design, setting: str, name: str):
    return next(ln for ln in compliance(with_overrides(design, [setting])) if ln.line == name)


def test_each_fix_sits_at_the_threshold(state):
    """The fix's value passes; moved 1% back toward the design's value it fails (a fix is the
    least change that makes the line pass, not any passing value)."""
    design, _, _, found = state
    assert found, "the tuned default design fails three lines"
    for name, line_fixes in found.items():
        fix = line_fixes.best
        assert fix is not None, name
        assert _moved_line(design, fix.setting, name).passed, fix.setting
        back = fix.value * (1.01 if fix.sense == "<=" else 0.99)
        worse = (
            fix.setting.split("=")[0]
            + "="
            + ",".join(
                f"{back!r}" if math.isclose(float(v), fix.value) else v for v in fix.setting.split("=")[1].split(",")
            )
        )
        assert not _moved_line(design, worse, name).passed, worse


def test_a_priced_fix_is_preferred_and_the_unpriced_one_kept(state):
    """The deflection: a thicker skin is priced by [cost] (0.654 in, as the synthesis chooses),
    a better counterbalance is not; the skin comes first, the counterbalance as the alternative."""
    _, _, _, found = state
    deflection = found["gimbal deflection"]
    assert deflection.best.key == "structure.skin_thickness_in" and deflection.best.cost > 0
    assert deflection.best.value == pytest.approx(0.6544, abs=1e-4)
    other = deflection.options[1]
    assert other.key == "structure.test_package_unbalance_inlb" and other.cost is None
    # Table 5's 0.0013 arcsec at 1 in-lb scales with the unbalance: 0.001 / 0.0013 in-lb.
    assert other.value == pytest.approx(0.001 / 0.0013, rel=1e-3)
