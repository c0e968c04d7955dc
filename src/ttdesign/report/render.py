"""Rendering the report: one page model, two renderings, the same strings in both.

The page (:class:`Page`) holds the summary, the key figures and the sections, each a sequence
of tables (already formatted, :class:`~ttdesign.report.formatting.FormattedTable`), figures,
data links and paragraphs. :func:`page_html` renders it through a Jinja2 template
(``templates/report.html.j2``, autoescaped, the stylesheet ``templates/report.css`` inlined
with its print rules for the PDF); :func:`page_markdown` writes the same content as Markdown.
Jinja2 keeps the page's markup in one readable template instead of strings assembled and
escaped by hand. Nothing here writes files.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from importlib import resources
from typing import TYPE_CHECKING, ClassVar

import jinja2

from ttdesign.report.formatting import FormattedTable

if TYPE_CHECKING:  # the summary's module reaches back here through the tables
    from ttdesign.report.summary import Summary

__all__ = [
    "DataLink",
    "FigureRef",
    "Page",
    "Paragraph",
    "SectionView",
    "TableItem",
    "page_html",
    "page_markdown",
    "stylesheet",
    "table_html",
    "table_markdown",
]


@dataclasses.dataclass(frozen=True)
class FigureRef:
    """A figure: the PNG shown, its caption, and the SVG it links to (full resolution)."""

    file: str
    caption: str
    link: str | None = None
    natural: bool = False  #: shown at its natural size in a scrolling box (a Diagram), not fitted
    kind: ClassVar[str] = "figure"


@dataclasses.dataclass(frozen=True)
class DataLink:
    """A table behind a figure, linked as CSV instead of printed."""

    file: str
    kind: ClassVar[str] = "data"


@dataclasses.dataclass(frozen=True)
class TableItem:
    """A formatted table and the CSV it links to."""

    table: FormattedTable
    csv: str | None = None
    kind: ClassVar[str] = "table"


@dataclasses.dataclass(frozen=True)
class Paragraph:
    """A sentence, optionally ending in a link."""

    text: str
    href: str | None = None
    link_text: str | None = None
    kind: ClassVar[str] = "text"


@dataclasses.dataclass(frozen=True)
class SectionView:
    """One section of the page: its anchor, title and items in order."""

    id: str
    title: str
    items: tuple[TableItem | FigureRef | DataLink | Paragraph, ...]


@dataclasses.dataclass(frozen=True)
class Page:
    """The whole report: summary first, then the key figures, links and sections."""

    design: str
    meta: str
    summary: Summary
    key_figures: tuple[FigureRef, ...]
    links: tuple[tuple[str, str], ...]  #: (label, href)
    sections: tuple[SectionView, ...]
    state: str = ""  #: what every number is of: the design state, requirement, budget, prediction
    datasheet: tuple[TableItem, ...] = ()  #: the first page's tables (Table 9, Table 10)


_ENV = jinja2.Environment(
    loader=jinja2.PackageLoader("ttdesign.report", "templates"),
    autoescape=True,
    undefined=jinja2.StrictUndefined,
    trim_blocks=True,
    lstrip_blocks=True,
    keep_trailing_newline=True,
)


def stylesheet() -> str:
    """The report's CSS (screen and print), inlined into the page."""
    return (resources.files("ttdesign.report") / "templates" / "report.css").read_text()


def table_html(table: FormattedTable, csv_href: str | None = None) -> str:
    """One table as HTML: a scrolling box with the table, its notes and its CSV link."""
    macro = _ENV.get_template("report.html.j2").module.table  # type: ignore[attr-defined]
    return str(macro(TableItem(table, csv_href))).strip() + "\n"


def page_html(page: Page) -> str:
    """The report page as one HTML document (images linked, stylesheet inlined)."""
    return _ENV.get_template("report.html.j2").render(page=page, css=stylesheet())


# -- Markdown ---------------------------------------------------------------------------------


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def table_markdown(table: FormattedTable) -> str:
    """One table as Markdown: title, header with units, numeric columns right-aligned, notes."""
    numeric = [
        bool(table.rows) and all(row[j].kind == "num" or not row[j].text for row in table.rows)
        for j in range(len(table.headers))
    ]
    lines = [f"### {table.title}", "", "| " + " | ".join(_md_cell(h) for h in table.headers) + " |"]
    lines.append("|" + "".join("---:|" if n else "---|" for n in numeric))
    lines += ["| " + " | ".join(_md_cell(c.text) for c in row) + " |" for row in table.rows]
    if table.notes:
        lines.append("")
        lines.extend(f"- {note}" for note in table.notes)
    return "\n".join(lines) + "\n"


def _summary_markdown(page: Page) -> list[str]:
    summary = page.summary
    out = ["## Summary", "", f"**{summary.verdict}**", ""]
    if summary.shortfalls:
        out += [
            "| failing line | predicted | required | short by | what binds | fix (the rest held) |",
            "|---|---:|---:|---:|---|---|",
        ]
        for s in summary.shortfalls:
            cells = [s.line, s.predicted, s.required, s.short_by, s.binds, s.fix or "none computed"]
            out.append("| " + " | ".join(_md_cell(c) for c in cells) + " |")
        out.append("")
    out += [f"- {note}" for note in summary.notes]
    return out


def _datasheet_markdown(page: Page) -> list[str]:
    out = [page.state, ""] if page.state else []
    return out + [table_markdown(item.table) for item in page.datasheet]


def _items_markdown(items: Sequence) -> list[str]:
    out = []
    for item in items:
        if item.kind == "table":
            out.append(table_markdown(item.table))
        elif item.kind == "figure":
            out.append(f"![{item.caption}]({item.file})\n")
        elif item.kind == "data":
            out.append(f"Data: [{item.file}]({item.file})\n")
        else:
            link = f" [{item.link_text or item.href}]({item.href})" if item.href else ""
            out.append(f"{item.text}{link}\n")
    return out


def page_markdown(page: Page) -> str:
    """The report as Markdown, with the same sections, tables and strings as the HTML."""
    out = [f"# Design report: {page.design}", "", page.meta, ""]
    out += _summary_markdown(page)
    out += [""] + [f"![{f.caption}]({f.file})" for f in page.key_figures] + [""]
    out.append(" · ".join(f"[{label}]({href})" for label, href in page.links) + "\n")
    out += _datasheet_markdown(page)
    out += ["## Contents", ""] + [f"{i}. [{s.title}](#{s.id})" for i, s in enumerate(page.sections, 1)] + [""]
    for i, section in enumerate(page.sections, 1):
        out += [f'<a id="{section.id}"></a>', "", f"## {i}. {section.title}", ""]
        out += _items_markdown(section.items)
    return "\n".join(out).rstrip("\n") + "\n"
