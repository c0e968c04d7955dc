"""The report as a document: which sections in which order, what each shows, the captions.

:func:`build_page` turns the computed sections, the summary and the names of the figure files
into the page model of :mod:`ttdesign.report.render`: the summary first, the three key figures
(pointing worst case, worst rate stability by axis, Fig. 6), the links, then the sections in
reading order (:data:`PAGE_ORDER`: the compliance, pointing, rate and its tuning, then the
supporting studies, the trades, the 3D view and the Diagram). Nothing here writes files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ttdesign.report.formatting import format_table, number
from ttdesign.report.render import DataLink, FigureRef, Page, Paragraph, SectionView, TableItem
from ttdesign.report.sections import SECTIONS
from ttdesign.report.summary import Summary
from ttdesign.report.tables import Table

__all__ = ["FIGURE_CAPTIONS", "KEY_FIGURES", "PAGE_ORDER", "build_page", "data_only", "scene_words"]

#: Sections in reading order (the ones a report computed; the Diagram closes the page).
PAGE_ORDER = (
    "compliance",
    "pointing",
    "montecarlo",
    "rate",
    "tuning",
    "limit",
    "fig5",
    "budget",
    "calibration",
    "trade_bearings",
    "trade_transducers",
    "trade_actuators",
    "trade_transmission",
    "trade_structure",
    "trade_todays_tables",
    "scene",
)
#: The summary's key figures, in order: file stem -> caption.
KEY_FIGURES = {
    "summary_pointing": "Pointing worst case of the component errors, by error and axis (Eq. 1-4)",
    "summary_rate_by_axis": "Worst 1-deg rate stability of each axis, with its rate and dominant source",
    "summary_fig6": "Fig. 6: 1-deg rate stability against rate, every axis",
}
#: Captions of the sections' figures, by file stem.
FIGURE_CAPTIONS = {
    "fig3": "Fig. 3: worst pointing error against the orthogonality error",
    "montecarlo": "Pointing error with random errors and angles, against the certified worst case",
    "fig6": "Fig. 6: rate stability and position jitter against rate (the design's loop, Table 4 budgets)",
    "tuning_fig6": "Fig. 6 of the design's loop and the tuned loop",
    "fig6_limit": "Fig. 6 with the limit of any LTI loop beside the loop judged by the compliance, and the 1 ppm line",
    "fig5": "Fig. 5: autocorrelation of the rate process at 1 rad/s, simulated and closed form",
    "allan": "Allan deviation of the rate at 1 rad/s",
    "calibration": "Inductosyn calibration against a divided circle; optical encoder heads",
    "trades": "The trades through the pointing and rate models",
}


def data_only(table: Table) -> bool:
    """Tables behind a figure: linked as CSV, not printed in the report."""
    return table.name.endswith("_histogram") or table.name in ("fig3_series", "fig5_autocorrelation")


def scene_words(extra: Mapping[str, Any]) -> tuple[str, str]:
    """The two phases of the 3D page's animation in words (from the ``scene`` section)."""
    angles = ", ".join(
        f"{axis} {number(math.degrees(a), 4)}°"
        for axis, a in zip(("outer", "middle", "inner"), extra["worst_angles"], strict=True)
    )
    rates = ", ".join(number(r) for r in extra["rates_dps"])
    return (
        f"to the worst-case pointing attitude ({angles}; {number(extra['worst_arcsec'])} arcsec)",
        f"rate run, {extra['how']}: {rates} deg/s (outer, middle, inner)",
    )


def _scene_items(extra: Mapping[str, Any], scene_file: str | None) -> tuple:
    if scene_file is None:
        return (Paragraph("The 3D page was not written (see the command's output)."),)
    first, second = scene_words(extra)
    seconds = number(extra["time"][-1] if extra["time"] else 0.0, 3)
    return (
        Paragraph(
            "The table as its SDF draws it (the base, a band of each gimbal's shell, the square tube and the test"
            f" package), in Drake's Meshcat: first {first}, then the {second} for {seconds} s. One self-contained"
            " HTML file (Meshcat's StaticHtml: viewer and meshes inlined) that opens without a network:",
            scene_file,
            scene_file,
        ),
    )


def _section_items(name: str, result: Any, figures: Sequence[str]) -> tuple:
    items: list = []
    for table in result.tables:
        if data_only(table):
            items.append(DataLink(f"{table.name}.csv"))
        else:
            items.append(TableItem(format_table(table), f"{table.name}.csv"))
    items += [FigureRef(f"{fig}.png", FIGURE_CAPTIONS.get(fig, fig), f"{fig}.svg") for fig in figures]
    return tuple(items)


def build_page(
    design_name: str,
    meta: str,
    summary: Summary,
    results: Mapping[str, Any],
    figures: Mapping[str, Sequence[str]],
    links: Sequence[tuple[str, str]],
    diagram: str,
    scene_file: str | None = None,
) -> Page:
    """The page model: ``results`` (section -> SectionResult), ``figures`` (section -> figure
    file stems written beside the page), the Diagram's SVG file and the 3D page's file."""
    sections = []
    for name in PAGE_ORDER:
        if name not in results:
            continue
        if name == "scene":
            items = _scene_items(results[name].extra, scene_file)
        else:
            items = _section_items(name, results[name], figures.get(name, ()))
        sections.append(SectionView(name, SECTIONS[name].title, items))
    diagram_figure = FigureRef(diagram, "The Diagram of the three-axis table")
    sections.append(SectionView("diagram", "The Drake Diagram (Fig. 4)", (diagram_figure,)))
    key = tuple(FigureRef(f"{stem}.png", caption, f"{stem}.svg") for stem, caption in KEY_FIGURES.items())
    return Page(design_name, meta, summary, key, tuple(links), tuple(sections))
