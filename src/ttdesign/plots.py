"""Figures (matplotlib, headless). Each function returns a Figure; report.py saves them."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ttdesign.tables import Table

__all__ = ["fig3"]


def fig3(series: Table, slopes: Table, paper_slope: float) -> Figure:
    """Fig. 3: worst pointing error against orthogonality error, one line per encoder/wobble."""
    data = np.array([[float(v) for v in row] for row in series.rows])
    fig, ax = plt.subplots(figsize=(7.0, 4.6), dpi=110)
    styles = {0.01: "-", 0.02: "--"}
    for enc in sorted(set(data[:, 0])):
        for wob in sorted(set(data[:, 1])):
            sel = (data[:, 0] == enc) & (data[:, 1] == wob)
            ax.plot(
                data[sel, 2],
                data[sel, 3],
                styles.get(enc, "-"),
                marker="o",
                ms=3,
                label=f"encoder {enc:g}, wobble {wob:g}",
            )
    x0 = float(data[:, 2].min())
    y0 = float(data[data[:, 2] == x0, 3].min())
    xs = np.array([x0, float(data[:, 2].max())])
    ax.plot(
        xs, y0 + paper_slope * (xs - x0), ":", color="k", label=f"paper slope {paper_slope:g} arcsec/arcsec"
    )
    fitted = slopes.column("fitted_slope")
    ax.set_title(f"Pointing error vs orthogonality (fitted slopes {min(fitted):.2f}-{max(fitted):.2f})")
    ax.set_xlabel("orthogonality error per axis, arcsec")
    ax.set_ylabel("max average pointing error, arcsec")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig
