"""Tables of a design synthesis (``ttdesign synthesize``): the changes against the input
design with their costs, the candidates the search looked at, and the Pareto front."""

from __future__ import annotations

import math

from ttdesign.analysis.table10 import POINTING_LINE
from ttdesign.design import design_from_dict
from ttdesign.optimization.synthesis import Synthesis
from ttdesign.report.compliance import compliance_table
from ttdesign.report.tables import Table

__all__ = ["candidates_table", "changes_table", "front_table", "synthesis_tables"]


def changes_table(syn: Synthesis) -> Table:
    """Every key the synthesized design changes, its value before and after, and the cost of
    that change alone (cost units; the loop gains and the disturbance view cost nothing).

    Parameters
    ----------
    syn : Synthesis
        The synthesis.

    Returns
    -------
    Table
        The table.
    """
    best = syn.best
    assert best is not None, "a synthesis with a result"
    rows = [[c.key, _shown(c.before), _shown(c.after), c.cost] for c in syn.changes]
    notes = [
        f"Chosen: {best.candidate.label}; total cost {best.cost:.4g} against {syn.input_cost:.4g} for the input design"
        f" ({best.cost - syn.input_cost:+.4g}); every cost is the [cost] section's assumption.",
        "A change's own cost is the input's cost with that one key changed (NaN: valid only with another change).",
    ]
    return Table(
        "synthesis_changes",
        "Synthesis: changes against the input design",
        ["key", "before", "after", "cost"],
        rows,
        notes,
    )


def candidates_table(syn: Synthesis) -> Table:
    """The candidates whose loops were tuned, in the order the search took them.

    Parameters
    ----------
    syn : Synthesis
        The synthesis.

    Returns
    -------
    Table
        The table.
    """
    youla = syn.structure == "youla"
    rows = []
    for r in syn.results:
        worst = next((ln.predicted for ln in r.lines if ln.line.startswith("rate stability")), math.nan)
        pointing = next((ln.predicted for ln in r.lines if ln.line == POINTING_LINE), math.nan)
        loop = [" ".join(r.youla_axes) or "none"] if youla else []
        head = [r.candidate.label, r.candidate.cost, r.lower_bound, r.feasible, r.cost, worst, pointing]
        rows.append([*head, *loop, r.reason])
    notes = [
        f"{syn.total} candidates; {syn.screened} dropped without tuning (a line that needs no loop fails even at"
        f" the best continuous values); {len(syn.results)} tuned; margin {syn.margin:g} on the modelled lines.",
        "The search stops when the cheapest verified candidate costs no more than the next candidate's lower bound.",
    ]
    if youla:
        notes.append(
            "youla_axes: the axes the candidate's design flies with Youla filters (tried on each axis whose cascade"
            " missed the rate goal, kept where they let the continuous values cost less)."
        )
    columns = ["candidate", "discrete_cost", "lower_bound", "feasible", "cost", "worst_rate_ppm", "pointing_arcsec"]
    return Table(
        "synthesis_candidates",
        "Synthesis: the candidates tuned",
        [*columns, *(["youla_axes"] if youla else []), "reason"],
        rows,
        notes,
    )


def front_table(syn: Synthesis) -> Table:
    """The Pareto front of cost against the worst rate stability and the pointing error.

    Parameters
    ----------
    syn : Synthesis
        The synthesis.

    Returns
    -------
    Table
        The table.
    """
    rows = [[cost, ppm, arcsec, label] for cost, ppm, arcsec, label in syn.front]
    notes = [
        "Each tuned candidate's loop, with the continuous values re-chosen for rate goals from 0.7 to 1.5 times"
        " the Table 10 line; the points no other point beats on cost, rate stability and pointing at once."
    ]
    return Table(
        "synthesis_front",
        "Synthesis: Pareto front (cost, worst 1-deg rate stability, pointing)",
        ["cost", "worst_rate_ppm", "pointing_arcsec", "candidate"],
        rows,
        notes,
    )


def synthesis_tables(syn: Synthesis) -> list[Table]:
    """The changes, the synthesized design's Table 10 compliance, the candidates, the front.

    Parameters
    ----------
    syn : Synthesis
        The synthesis.

    Returns
    -------
    list[Table]
        The tables.
    """
    best = syn.best
    assert best is not None and best.data is not None, "a synthesis with a result"
    compliance = compliance_table(best.lines, design_from_dict(best.data))
    compliance.name = "synthesis_compliance"
    return [changes_table(syn), compliance, candidates_table(syn), front_table(syn)]


def _shown(value) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)
