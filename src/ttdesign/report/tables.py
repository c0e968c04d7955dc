"""Result tables: plain data with CSV, Markdown and HTML renderings (no file writing here).

The CSV keeps the machine column names and every float at full precision (``repr``); the
Markdown and HTML show the strings of :mod:`ttdesign.report.formatting` (the one formatter),
rendered by :mod:`ttdesign.report.render`.
"""

from __future__ import annotations

import csv
import dataclasses
import io
from collections.abc import Sequence
from typing import Any

from ttdesign.report import render
from ttdesign.report.formatting import format_table

__all__ = ["Table"]


@dataclasses.dataclass
class Table:
    """A named table: ``columns`` (machine names with units, e.g. ``rate_dps``), ``rows`` and
    notes in words. ``formats`` maps a column to a rule of :func:`ttdesign.report.formatting.format_table`
    (``requirement``, ``margin:<column>``, ``against:<column>``, ``sig:<n>``); other columns
    follow the default rules."""

    name: str
    title: str
    columns: Sequence[str]
    rows: Sequence[Sequence[Any]]
    notes: list[str] = dataclasses.field(default_factory=list)
    formats: dict[str, str] = dataclasses.field(default_factory=dict)

    def column(self, name: str) -> list[Any]:
        i = list(self.columns).index(name)
        return [row[i] for row in self.rows]

    def to_csv(self) -> str:
        """Machine column names, every float as ``repr`` (full precision)."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(self.columns)
        for row in self.rows:
            # float(v): a NumPy scalar's repr would be np.float64(...), not the number.
            writer.writerow([repr(float(v)) if isinstance(v, float) else v for v in row])
        return out.getvalue()

    def to_markdown(self) -> str:
        """The table in Markdown, as the report shows it (headers with units, formatted cells)."""
        return render.table_markdown(format_table(self))

    def to_html(self, csv_href: str | None = None) -> str:
        """The table as an HTML ``<table>`` (the same strings as :meth:`to_markdown`) with its
        title, notes and a link to its CSV."""
        return render.table_html(format_table(self), csv_href)

    def as_dicts(self) -> list[dict[str, Any]]:
        return [dict(zip(self.columns, row, strict=True)) for row in self.rows]
