"""The synthesis's parts against independent computations: the cost model against the design
it is applied to, the screen's prune, the rate model of a held loop against fresh closed
forms, the conic program against a brute-force search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ttdesign.analysis.limit import limit_study
from ttdesign.analysis.rate_stability import RateAnalyzer, sweep_rates
from ttdesign.analysis.table10 import compliance
from ttdesign.cli.common import STRUCTURES
from ttdesign.design import DesignError, design_from_dict, design_to_dict, load_design, units
from ttdesign.models.variants.inductosyn import INDUCTOSYN
from ttdesign.models.variants.optical_encoder import ENCODER_BITS, ENCODER_HEADS
from ttdesign.optimization import synthesis as S
from ttdesign.report.pipeline import write_synthesis

CALIBRATED = INDUCTOSYN.key("calibrated")
DRIVE_NOISE = INDUCTOSYN.key("drive_noise_arcsec_rms")

A = units.ARCSEC


@pytest.fixture(scope="module")
def components():
    return load_design(overrides=["simulation.disturbances=components"])


def test_every_combination_once_with_the_cost_of_the_design_it_makes(components):
    pool = S.candidates(components)
    sensors = 2 + len(ENCODER_HEADS) * len(ENCODER_BITS)
    assert len(pool) == sensors * 2 * 4 * 2 * 2 * 2
    assert len({c.settings for c in pool}) == len(pool)
    assert [c.cost for c in pool] == sorted(c.cost for c in pool)
    base = design_to_dict(components)
    for c in pool[:: len(pool) // 40]:
        # design_cost reads the design; the candidate's cost was summed from the choices.
        made = design_from_dict(S._with(base, c.settings))
        assert S.design_cost(made) - S._continuous_cost(made) == pytest.approx(c.cost, abs=1e-12)


def test_the_paper_table_costs_what_its_choices_add_up_to(components):
    c = components.cost
    expected = (
        c.inductosyn
        + c.inductosyn_calibration
        + c.magnetic_bearing
        + c.induction_laminated_copper
        + c.roll_rings
        + c.cfrp
    )
    assert S.design_cost(components) == pytest.approx(expected)  # continuous values at their references


def test_a_wobbling_bearing_is_dropped_without_tuning(components):
    base = design_to_dict(components)
    pool = S.candidates(components)
    air = next(c for c in pool if dict(c.settings)[S.BEARING] == "air")
    result = S.screen(base, air, 0.0)
    assert result.data is None
    wobble = {ln.line: ln for ln in result.failed}["axis wobble"]
    # Certified: the bearing's wobble is no continuous value's business (Table 6: ~0.5 arcsec).
    assert wobble.predicted == pytest.approx(max(components.bearing.variants["air"].wobble) / A)


def test_the_noise_line_sets_the_drive_noise_it_needs(components):
    """The screen's bisection against the closed form hypot(drive, thermal) <= 0.01 arcsec."""
    base = design_to_dict(components)
    paper = next(
        c
        for c in S.candidates(components)
        if dict(c.settings)
        == {
            **dict(c.settings),
            S.SENSOR: "inductosyn",
            CALIBRATED: True,
            S.BEARING: "magnetic",
            S.MOTOR: "induction_laminated_copper",
            S.RINGS: "roll_rings",
            S.MATERIAL: "cfrp",
            S.ESTIMATOR: "two_state",
        }
    )
    result = S.screen(S._with(base, [("materials.cfrp.gravity_1inlb_unbalance_arcsec", 0.0009)]), paper, 0.0)
    thermal = components.sensor.variants["inductosyn"].thermal_noise / A
    exact = math.sqrt(0.01**2 - thermal**2)
    assert S._get(result.data, DRIVE_NOISE) == pytest.approx(exact, rel=2 * S.BISECTION_TOL)
    assert S._get(result.data, DRIVE_NOISE) <= exact


@pytest.fixture(scope="module")
def held(components):
    """A loop held fixed and its rate model (the design's own loop: no tuning needed)."""
    return S.rate_points(components), components


def test_the_held_loop_model_is_the_closed_form_at_other_values(held):
    """Quadratic in the unbalance residual, proportional to the sensor variance and to the
    square of the ripple residual: checked against fresh closed forms with the values
    written into the design."""
    points, design = held
    assert points.ripple_knob and points.noise_knob
    rates = sweep_rates(design)
    for noise, residual, ripple in ((0.01, 0.1, 1.0), (0.004, 0.1, 0.5), (0.01, 0.02, 0.1), (0.006, 0.5, 0.0)):
        changed = load_design(
            overrides=[
                "simulation.disturbances=components",
                f"{DRIVE_NOISE}={noise}",
                f"{S.UNBALANCE}={1.0 - residual}",
                f"{S.RIPPLE}={ripple}",
            ]
        )
        analyzer = RateAnalyzer(changed)
        fresh = np.concatenate([analyzer.interval_ppms(axis, rates) for axis in range(3)])
        model = np.sqrt(points.variance(noise, residual, ripple))
        np.testing.assert_allclose(model, fresh, rtol=1e-8)


def _grid_variance(points, s, w, r):
    """The held-loop variance at every point (last axis) for arrays of values (broadcast)."""
    s, w, r = (np.asarray(v)[..., None] for v in (s, w, r))
    return points.alpha * s**2 + points.beta * (1.0 - points.mu - w) ** 2 + points.rho * r**2 + points.gamma


def test_the_program_finds_the_cheapest_values_a_grid_finds(held):
    """Clarabel's optimum against a brute-force grid over (drive noise, unbalance residual,
    ripple residual): no grid point meeting the goal is cheaper, and the optimum meets it."""
    points, design = held
    goal = 0.9 * float(np.sqrt(points.variance(0.01, 0.1, 1.0).max()))
    choice = S.rate_program(points, design, goal, 0.01, 1.0)
    assert isinstance(choice, S.RateChoice)
    assert choice.worst_ppm <= goal
    c = design.cost

    def cost(s, w, r):
        return (
            c.unbalance_residual.weight * np.maximum(c.unbalance_residual.reference / w - 1.0, 0.0)
            + c.inductosyn_drive_noise.weight * np.maximum(c.inductosyn_drive_noise.reference / (s * A) - 1.0, 0.0)
            + c.ripple_residual.weight * np.maximum(c.ripple_residual.reference / r - 1.0, 0.0)
        )

    s, w, r = choice.drive_noise_arcsec, choice.unbalance_residual, choice.ripple_residual
    # The program's cost is the design's: the same formula design_cost applies.
    assert choice.cost == pytest.approx(
        S._tightening(c.unbalance_residual, w)
        + S._tightening(c.inductosyn_drive_noise, s * A)
        + S._tightening(c.ripple_residual, r),
        abs=1e-7,
    )
    gs, gw, gr = np.meshgrid(
        np.geomspace(c.inductosyn_drive_noise.floor / A, 0.01, 60),
        np.geomspace(c.unbalance_residual.floor, 1.0, 80),
        np.geomspace(c.ripple_residual.floor, 1.0, 60),
        indexing="ij",
    )
    ok = _grid_variance(points, gs, gw, gr).max(axis=-1) <= goal**2
    best = float(cost(gs, gw, gr)[ok].min()) if ok.any() else math.inf
    assert choice.cost <= best + 1e-9
    # Locally optimal too: a step toward cheaper (a noisier drive, a larger residual) breaks
    # the goal, unless the value already sits at its cheap end.
    for step in ((s * 1.001, w, r), (s, w * 1.001, r), (s, w, r * 1.001)):
        at_end = step[0] > 0.01 or step[1] > 1.0 or step[2] > 1.0 or cost(*step) == cost(s, w, r)
        assert at_end or points.variance(*step).max() > goal**2


def test_a_goal_out_of_reach_names_the_points(held):
    points, design = held
    floor = S.rate_program(points, design, 1e-3, 0.01)
    assert isinstance(floor, list) and floor
    assert all("deg/s" in name for name in floor)


#: A cost model that prices every discrete alternative to the paper's choices out of reach, so
#: the search is left with the sensor's calibration, the continuous values and the loops (the
#: whole search on the default costs is measured in docs/model.md, minutes, not a test).
PAPER_CHOICES_ONLY = [
    f"cost.{key}=100"
    for key in (
        "optical_encoder",
        "air_bearing",
        "synchronous_surface_wound",
        "synchronous_ironless",
        "induction_ironless_drag_cup",
        "slip_rings",
        "aluminum",
        "three_state_estimator",
    )
]


@pytest.fixture(scope="module")
def synthesized(tmp_path_factory):
    """The synthesis of the default design under :data:`PAPER_CHOICES_ONLY`, written out."""
    design = load_design(overrides=PAPER_CHOICES_ONLY)
    syn = S.synthesize(design, workers=1)
    out = tmp_path_factory.mktemp("synthesis") / "out"
    write_synthesis(syn, out)
    return design, syn, out


def test_the_written_design_meets_every_line_by_the_compliance_path(synthesized):
    """The file the synthesis writes, loaded as a user would, passes every Table 10 line in
    the compliance that the report runs (its own closed form for the rate line)."""
    design, syn, out = synthesized
    loaded = load_design(out / "design.toml")
    lines = compliance(loaded)
    assert len(lines) == 20
    failed = [(ln.line, ln.predicted, ln.required) for ln in lines if not ln.passed]
    assert not failed
    # The input fails some lines (that is why it needed a synthesis), and costs less.
    assert any(not ln.passed for ln in compliance(design))
    assert S.design_cost(loaded) == pytest.approx(syn.best.cost)
    assert syn.best.cost >= syn.input_cost


def test_no_chosen_change_can_be_undone(synthesized):
    """Minimality: reverting any one change (back to the input's value) either breaks a line
    or saves nothing."""
    _, syn, _ = synthesized
    chosen = syn.best.data
    assert syn.changes
    # No value moved by a roundoff: each change is a real one or a free one (the gains).
    assert not [c.key for c in syn.changes if 0.0 < abs(c.cost) < 1e-9]
    for change in syn.changes:
        try:
            reverted = design_from_dict(S._with(chosen, [(change.key, change.before)]))
        except DesignError:
            continue  # valid only together with another change
        saves = S.design_cost(design_from_dict(chosen)) - S.design_cost(reverted)
        if saves <= 1e-12:
            continue
        assert any(not ln.passed for ln in compliance(reverted)), change.key


def test_a_rate_line_out_of_reach_says_what_the_limit_of_any_loop_is(components):
    """When the rate line stops every candidate, the evidence is the limit of any LTI loop at
    the candidate's best values: above a goal of 0.05 ppm (margin 0.95) on some axis, which no
    loop can then meet (a hardware problem), with the limit's own numbers."""
    base = design_to_dict(components)
    paper = _paper_candidate(components)
    screened = S.screen(base, paper, 0.0)
    failed = S.CandidateResult(paper, screened.lower_bound, False, reason="rate stability over 1 deg, all axes: x")
    text = S._limit_evidence([failed], {paper.label: screened}, 0.95)
    best = design_from_dict(S._with(screened.data, S._best_values(screened.data, components)))
    verdicts = limit_study(best, goal_ppm=0.05)
    hardware = [v for v in verdicts if v.verdict == "hardware problem"]
    assert hardware, [v.summary() for v in verdicts]
    for v in hardware:
        assert v.summary() in text
    # A candidate stopped by another line gives no limit evidence.
    other = S.CandidateResult(paper, screened.lower_bound, False, reason="verification: gimbal deflection")
    assert S._limit_evidence([other], {paper.label: screened}, 0.95) == ""


def test_candidates_in_flight_search_as_one_worker_does(components, monkeypatch):
    """Two candidates in flight make the search one worker makes: the same candidates tuned, the
    same dropped without tuning, the same answer. A stand-in evaluation (run at submission,
    read later) makes the first candidate feasible at its lower bound, so its result lowers the
    bound below the next candidate's while that one is in flight: one worker would never have
    tuned it, and its step is undone."""
    first: list[float] = []
    events: list[str] = []

    def stand_in(task):
        screened = task[0]
        first.append(screened.lower_bound)
        return S.CandidateResult(screened.candidate, screened.lower_bound, True, first[0], screened.data)

    def submit(self, func, task):
        events.append("submit")
        result = func(task)

        def read():
            events.append("read")
            yield 0, result

        return read()

    monkeypatch.setattr(S.TaskPool, "submit", submit)
    monkeypatch.setattr(S, "_evaluate_task", stand_in)
    runs = {}
    for workers in (1, 2):
        first.clear()
        events.clear()
        runs[workers] = S.synthesize(components, workers=workers)
    assert "submit,submit,read" in ",".join(events)  # two were in flight
    one, two = runs[1], runs[2]
    assert [r.candidate.label for r in one.results] == [r.candidate.label for r in two.results]
    assert len(one.results) == 1 and one.screened == two.screened
    assert one.best.candidate == two.best.candidate


#: A drive with four times the paper's ripple (0.2 % of the torque): the cascade tuned on the
#: paper's hardware misses the rate goal on the inner axis unless the compensation is bought.
RIPPLE_X4 = "motor.types.induction_laminated_copper.ripple_percent=0.2"


@pytest.fixture(scope="module")
def rippling():
    """The paper's hardware with :data:`RIPPLE_X4`, screened, on a five-rate sweep (for time);
    its candidate evaluated with the cascade alone and with the Youla choice (one round, the
    filters' first basis level)."""
    design = load_design(overrides=["simulation.disturbances=components", "rate_test.sweep_points=5", RIPPLE_X4])
    screened = S.screen(design_to_dict(design), _paper_candidate(design), 0.0)
    assert screened.data is not None
    runs = {k: S.evaluate_candidate(screened, rounds=1, structure=k, levels=(0,)) for k in S.STRUCTURES}
    return screened, runs


def _paper_candidate(design):
    """The candidate of the paper's choices (Table 9): calibrated Inductosyn, magnetic bearing,
    laminated induction motor, roll rings, CFRP, the two-state estimator."""
    return next(
        c
        for c in S.candidates(design)
        if {k: v for k, v in c.settings if k in (S.SENSOR, CALIBRATED, S.BEARING, S.RINGS, S.ESTIMATOR)}
        == {S.SENSOR: "inductosyn", CALIBRATED: True, S.BEARING: "magnetic", S.RINGS: "roll_rings",
            S.ESTIMATOR: "two_state"}
        and dict(c.settings)[S.MOTOR] == "induction_laminated_copper"
        and dict(c.settings)[S.MATERIAL] == "cfrp"
    )  # fmt: skip


def test_the_youla_choice_flies_hardware_the_cascade_must_buy_compensation_for(rippling):
    """With the Youla choice the synthesis flies the inner axis with filters and keeps the
    ripple compensation the screen chose (the candidate at its lower bound), where the cascade
    alone has to buy more compensation; both written designs pass every Table 10 line in the
    compliance the report runs (the rate line by the closed form of their own loops)."""
    screened, runs = rippling
    cascade, youla = runs["cascade"], runs["youla"]
    assert cascade.feasible and youla.feasible, (cascade.reason, youla.reason)
    assert cascade.youla_axes == () and youla.youla_axes == ("inner",)
    assert cascade.cost > screened.lower_bound * (1 + 1e-6)  # compensation bought
    assert screened.lower_bound * (1 - 1e-9) <= youla.cost < cascade.cost
    for run in (cascade, youla):
        design = design_from_dict(run.data)
        failed = [(ln.line, ln.predicted) for ln in compliance(design) if not ln.passed]
        assert not failed, failed
        assert S.design_cost(design) == pytest.approx(run.cost)
    filtered = design_from_dict(youla.data)
    assert len(filtered.youla.inner.model_states) == 5
    assert filtered.youla.inner.servo_period == filtered.simulation.servo_period
    assert not filtered.youla.outer.model_states and not filtered.youla.middle.model_states


def test_the_filters_are_one_change_that_costs_nothing(rippling):
    """The change table shows an axis's filters as one change (not a dozen lists of numbers),
    costing nothing: they are software."""
    screened, runs = rippling
    found = [c for c in S.changes(screened.data, runs["youla"].data) if c.key.startswith("youla")]
    assert [(c.key, c.before, c.after, c.cost) for c in found] == [
        ("youla.inner", "the cascade alone", "Youla filters, 5 rate bands", 0.0)
    ]


def test_an_unknown_structure_is_refused_before_any_work(components):
    with pytest.raises(DesignError, match=r"^--structure: got 'pid'; allowed: cascade, youla$"):
        S.synthesize(components, structure="pid")


def test_the_command_line_offers_the_synthesis_structures():
    assert STRUCTURES == S.STRUCTURES
