"""The pointing study against the paper (system level: design file -> tables -> files)."""

import csv
import importlib.util
from pathlib import Path

import pytest

from ttdesign.report.pointing_tables import (
    fig3_series,
    fig3_slopes,
    table1_comparison,
    table3_comparison,
    table10_budget,
)

ROOT = Path(__file__).resolve().parents[1]


def test_table3_agrees_to_printed_digits(design):
    table = table3_comparison(design)
    assert all(table.column("agrees_to_printed_digit"))
    assert len(table.rows) == 5


def test_fig3_slope_disagreement_is_reported(design, paper):
    """The model's slopes stay below the orthogonality-only worst case (convexity and scaling),
    so the paper's 3.5 is out of reach; the table says so and keeps the paper's number beside."""
    slopes = fig3_slopes(fig3_series(design, points=5), design)
    limit = slopes.rows[0][5]
    for row in slopes.rows:
        assert 0 < row[2] < limit < paper["fig3"]["slope_arcsec_per_arcsec"]
        assert row[3] == paper["fig3"]["slope_arcsec_per_arcsec"]
    assert any("does not reach 3.5" in note for note in slopes.notes)


def test_table1_rss_reproduced(design, paper):
    table = table1_comparison(design)
    for paper_value, ours, eq4 in zip(
        table.column("paper_rss_arcsec"),
        table.column("ttdesign_rss_arcsec"),
        table.column("eq4_worst_arcsec"),
        strict=True,
    ):
        assert round(ours, 2) == paper_value
        assert eq4 > ours  # a worst case over angles and signs exceeds the root sum square


def test_table10_budget_by_linearity(design):
    """0.02 arcsec on every error: 0.02 x the all-ones worst case of Table 3 (homogeneity)."""
    row = table10_budget(design).rows[0]
    ones = table3_comparison(design).rows[3][4]
    assert row[4] == pytest.approx(0.02 * ones, rel=1e-5)
    assert row[-1] is False  # 0.129 arcsec does not meet 0.1


def test_study_script_writes_its_outputs(tmp_path):
    spec = importlib.util.spec_from_file_location("pointing_study_script", ROOT / "studies" / "pointing_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "pointing"
    assert module.main(["--out", str(out)]) == 0
    for name in (
        "table3.csv",
        "table3.md",
        "fig3.png",
        "fig3.svg",
        "fig3_slopes.csv",
        "table1.csv",
        "table10_pointing.csv",
        "pointing_study.md",
    ):
        assert (out / name).stat().st_size > 0, name
    with open(out / "table3.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [float(r["paper_arcsec"]) for r in rows] == [2.2, 3.5, 2.2, 6.4, 0.1]
    assert not list(tmp_path.glob(".*"))  # no temporary leftovers
