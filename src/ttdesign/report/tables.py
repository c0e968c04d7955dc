"""Result tables: plain data with CSV and Markdown renderings (no file writing here)."""

from __future__ import annotations

import csv
import dataclasses
import html
import io
import math
from collections.abc import Sequence
from typing import Any

__all__ = ["Table", "fmt"]


def fmt(value: Any, digits: int = 4) -> str:
    """A compact text form of a table cell: numbers to ``digits`` significant digits."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        if value == 0:
            return "0"
        if abs(value) >= 1e5 or abs(value) < 1e-3:
            return f"{value:.{digits - 1}e}"
        return f"{value:.{digits}g}"
    return str(value)


@dataclasses.dataclass
class Table:
    """A named table: ``columns`` (with units in the names), ``rows`` and notes in words."""

    name: str
    title: str
    columns: Sequence[str]
    rows: list[Sequence[Any]]
    notes: list[str] = dataclasses.field(default_factory=list)

    def column(self, name: str) -> list[Any]:
        i = list(self.columns).index(name)
        return [row[i] for row in self.rows]

    def to_csv(self) -> str:
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            writer.writerow([repr(v) if isinstance(v, float) else v for v in row])
        return out.getvalue()

    def to_markdown(self, digits: int = 4) -> str:
        lines = [f"### {self.title}", "", "| " + " | ".join(self.columns) + " |"]
        lines.append("|" + "---|" * len(self.columns))
        for row in self.rows:
            lines.append("| " + " | ".join(fmt(v, digits) for v in row) + " |")
        if self.notes:
            lines.append("")
            lines.extend(f"- {note}" for note in self.notes)
        return "\n".join(lines) + "\n"

    def to_html(self, digits: int = 4, csv_href: str | None = None) -> str:
        """The table as an HTML ``<table>`` with its title, notes and a link to its CSV."""
        esc = html.escape
        out = [f'<table id="{esc(self.name)}">', f"<caption>{esc(self.title)}</caption>", "<thead><tr>"]
        out += [f"<th>{esc(str(c))}</th>" for c in self.columns]
        out.append("</tr></thead><tbody>")
        for row in self.rows:
            cells = []
            for v in row:
                text = fmt(v, digits)
                cls = ' class="fail"' if text == "FAIL" else (' class="pass"' if text == "pass" else "")
                cells.append(f"<td{cls}>{esc(text)}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        out.append("</tbody></table>")
        if self.notes:
            out.append('<ul class="notes">' + "".join(f"<li>{esc(n)}</li>" for n in self.notes) + "</ul>")
        if csv_href:
            out.append(f'<p class="csv"><a href="{esc(csv_href)}">{esc(csv_href)}</a></p>')
        return "\n".join(out) + "\n"

    def as_dicts(self) -> list[dict[str, Any]]:
        return [dict(zip(self.columns, row, strict=True)) for row in self.rows]
