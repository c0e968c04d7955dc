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

from ttdesign.models.kinematics import AXIS_NAMES
from ttdesign.report.datasheet import state_sentence
from ttdesign.report.formatting import format_table, number
from ttdesign.report.render import DataLink, FigureRef, Page, Paragraph, SectionView, TableItem
from ttdesign.report.results import SceneData
from ttdesign.report.sections import SECTIONS
from ttdesign.report.summary import Summary
from ttdesign.report.tables import Table

__all__ = ["KEY_FIGURES", "PAGE_ORDER", "build_page", "data_only", "scene_words"]

#: Sections in reading order: the registry's (the ones a report computed; the Diagram closes
#: the page), without the per-axis tuning (shown by the ``tuning`` section).
PAGE_ORDER = tuple(name for name, section in SECTIONS.items() if section.stage != "loop")
#: The summary's key figures, in order: file stem -> caption.
KEY_FIGURES = {
    "summary_pointing": "Pointing worst case of the component errors, by error and axis (Eq. 1-4): the prediction",
    "summary_rate_by_axis": "Predicted worst 1-deg rate stability of each axis (the component models' disturbances,"
    " this design's loop), with its rates and dominant sources",
    "summary_fig6": "Predicted 1-deg rate stability against rate, every axis (the component models' disturbances)",
}


def data_only(table: Table) -> bool:
    """Tables behind a figure: linked as CSV, not printed in the report."""
    return table.name.endswith("_histogram") or table.name in ("fig3_series", "fig5_autocorrelation")


def scene_words(data: SceneData) -> tuple[str, str]:
    """The two phases of the 3D page's animation in words (from the ``scene`` section)."""
    angles = ", ".join(
        f"{axis} {number(math.degrees(a), 4)}°" for axis, a in zip(AXIS_NAMES, data.worst_angles, strict=True)
    )
    rates = ", ".join(number(r) for r in data.rates_dps)
    return (
        f"to the worst-case pointing attitude ({angles}; {number(data.worst_arcsec)} arcsec)",
        f"rate run, {data.how}: {rates} deg/s (outer, middle, inner)",
    )


def _scene_items(data: SceneData, scene_file: str | None) -> tuple:
    if scene_file is None:
        return (Paragraph("The 3D page was not written (see the command's output)."),)
    first, second = scene_words(data)
    seconds = number(data.time[-1] if data.time else 0.0, 3)
    return (
        Paragraph(
            "The table as its SDF draws it (the base, a band of each gimbal's shell, the square tube and the test"
            f" package), in Drake's Meshcat: first {first}, then the {second} for {seconds} s. One self-contained"
            " HTML file (Meshcat's StaticHtml: viewer and meshes inlined) that opens without a network:",
            scene_file,
            scene_file,
        ),
    )


def _section_items(name: str, result: Any, figures: Sequence[tuple[str, str]]) -> tuple:
    items: list = []
    for table in result.tables:
        if data_only(table):
            items.append(DataLink(f"{table.name}.csv"))
        else:
            items.append(TableItem(format_table(table), f"{table.name}.csv"))
    items += [FigureRef(f"{stem}.png", caption, f"{stem}.svg") for stem, caption in figures]
    return tuple(items)


def build_page(
    design_name: str,
    meta: str,
    summary: Summary,
    results: Mapping[str, Any],
    figures: Mapping[str, Sequence[tuple[str, str]]],
    links: Sequence[tuple[str, str]],
    diagrams: tuple[str, str],
    scene_file: str | None = None,
    datasheet: Sequence[Table] = (),
) -> Page:
    """The page model: ``results`` (section -> SectionResult), ``figures`` (section -> the stems
    and captions of its figure files, written beside the page), the Diagram's SVG files (one
    axis servo, the whole table), the 3D page's file and the first page's tables."""
    sections = []
    for name in PAGE_ORDER:
        if name not in results:
            continue
        if name == "scene":
            items = _scene_items(results[name].data, scene_file)
        else:
            items = _section_items(name, results[name], figures.get(name, ()))
        sections.append(SectionView(name, SECTIONS[name].title, items))
    axis_file, whole_file = diagrams
    axis_figure = FigureRef(
        axis_file,
        "Fig. 4 as the Diagram builds it: the inner axis's servo (every axis has the same), at its natural size",
        axis_file,
        natural=True,
    )
    whole = Paragraph(
        "The whole Diagram (three axis servos, the gimbals' MultibodyPlant, the feedforward):", whole_file
    )
    sections.append(SectionView("diagram", "The Drake Diagram (Fig. 4)", (axis_figure, whole)))
    key = tuple(FigureRef(f"{stem}.png", caption, f"{stem}.svg") for stem, caption in KEY_FIGURES.items())
    data = results["compliance"].data
    sheet = tuple(TableItem(format_table(t), f"{t.name}.csv") for t in datasheet)
    return Page(design_name, meta, summary, key, tuple(links), tuple(sections), state_sentence(data.loop), sheet)
