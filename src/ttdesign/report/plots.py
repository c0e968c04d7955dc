"""Figures (matplotlib, headless). Each function returns a Figure; the report's pipeline
(:mod:`ttdesign.report.pipeline`) saves them."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

from ttdesign.design import units
from ttdesign.design.schema import AXES as AXIS_NAMES

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from ttdesign.report.results import RateCurve
from ttdesign.report.tables import Table
from ttdesign.report.tuning_tables import label_words

__all__ = [
    "allan",
    "calibration",
    "fig3",
    "fig5",
    "fig6",
    "fig6_limit",
    "montecarlo",
    "simulation",
    "simulation_csv",
    "summary_fig6",
    "summary_pointing",
    "summary_rate_by_axis",
    "synthesis_front",
    "trades",
    "tuning_fig6",
]

#: Size of the summary's three key figures (inches at 100 dpi: 440 x 300 px, three to a row).
KEY_FIGURE_SIZE = (4.4, 3.0)
_AXIS_COLORS = {"outer": "C0", "middle": "C1", "inner": "C2"}


def fig3(series: Table, slopes: Table, paper_slope: float) -> Figure:
    """Fig. 3: worst pointing error against orthogonality error, one line per encoder/wobble.

    Parameters
    ----------
    series : Table
        The Fig. 3 series.
    slopes : Table
        Their slopes.
    paper_slope : float
        The paper's slope (arcsec/arcsec).

    Returns
    -------
    Figure
        The figure.
    """
    data = np.array([[float(v) for v in row] for row in series.rows])
    fig, ax = plt.subplots(figsize=(7.0, 4.6), dpi=110)
    styles = {0.01: "-", 0.02: "--"}
    # Curves that coincide (an encoder and a wobble error enter the worst case alike, so encoder
    # 0.01 with wobble 0.02 is encoder 0.02 with wobble 0.01) are drawn once, with both labels:
    # drawn twice, one hides under the other.
    drawn: list[tuple[np.ndarray, list[str], str]] = []
    for enc in sorted(set(data[:, 0])):
        for wob in sorted(set(data[:, 1])):
            sel = (data[:, 0] == enc) & (data[:, 1] == wob)
            label = f"encoder {enc:g}, wobble {wob:g}"
            same = next((d for d in drawn if np.allclose(d[0], data[sel][:, 2:4], rtol=1e-9)), None)
            if same is not None:
                same[1].append(label)
            else:
                drawn.append((data[sel][:, 2:4], [label], styles.get(enc, "-")))
    for curve, labels, style in drawn:
        ax.plot(curve[:, 0], curve[:, 1], style, marker="o", ms=3, label=" = ".join(labels))
    x0 = float(data[:, 2].min())
    y0 = float(data[data[:, 2] == x0, 3].min())
    xs = np.array([x0, float(data[:, 2].max())])
    ax.plot(xs, y0 + paper_slope * (xs - x0), ":", color="k", label=f"paper slope {paper_slope:g} arcsec/arcsec")
    fitted = slopes.column("fitted_slope")
    ax.set_title(f"Pointing error vs orthogonality (fitted slopes {min(fitted):.2f}-{max(fitted):.2f})")
    ax.set_xlabel("orthogonality error per axis, arcsec")
    ax.set_ylabel("max average pointing error, arcsec")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def simulation_csv(result) -> str:
    """CSV of the logged signals in edge units (deg, arcsec, deg/s, N m).

    Parameters
    ----------
    result : ttdesign.analysis.simulate.SimulationResult
        The simulation.

    Returns
    -------
    str
        CSV text.
    """

    out = io.StringIO()
    names = ["time_s"]
    columns = [result.time]
    axes = AXIS_NAMES
    for i, axis in enumerate(axes):
        err = (result.angle[:, i] - result.signals["commanded_angle"][:, i]) / units.ARCSEC
        names += [f"{axis}_angle_deg", f"{axis}_rate_dps", f"{axis}_error_arcsec", f"{axis}_torque_Nm"]
        columns += [
            result.angle[:, i] / units.DEG,
            result.rate[:, i] / units.DEG,
            err,
            result.signals["axis_torque"][:, i],
        ]
    out.write(",".join(names) + "\n")
    for row in np.column_stack(columns):
        out.write(",".join(f"{v:.12g}" for v in row) + "\n")
    return out.getvalue()


def simulation(result) -> Figure:
    """Rate error (ppm of the command), position error (arcsec) and torque of each axis.

    Parameters
    ----------
    result : ttdesign.analysis.simulate.SimulationResult
        The simulation.

    Returns
    -------
    Figure
        The figure.
    """

    fig, axes = plt.subplots(3, 1, figsize=(8.0, 7.0), dpi=110, sharex=True)
    names = AXIS_NAMES
    for i, name in enumerate(names):
        rate = result.rates[i]
        err = (result.angle[:, i] - result.signals["commanded_angle"][:, i]) / units.ARCSEC
        if rate != 0.0:
            axes[0].plot(result.time, units.ppm(result.rate[:, i] / rate - 1.0), lw=0.8, label=name)
        else:
            axes[0].plot(result.time, result.rate[:, i] / units.ARCSEC, lw=0.8, label=f"{name} (arcsec/s)")
        axes[1].plot(result.time, err, lw=0.8, label=name)
        axes[2].plot(result.time, result.signals["axis_torque"][:, i], lw=0.8, label=name)
    axes[0].set_ylabel("rate error, ppm")
    axes[1].set_ylabel("angle - command, arcsec")
    axes[2].set_ylabel("motor torque, N m")
    axes[2].set_xlabel("time, s")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Three-axis simulation (rate mode)")
    fig.tight_layout()
    return fig


def fig6(table: Table, goal_ppm: float = 1.0) -> Figure:
    """Fig. 6: rate stability (interval, Eq. 6, instantaneous) and position jitter vs rate.

    Parameters
    ----------
    table : Table
        The sweep table.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    Figure
        The figure.
    """
    axes_names = AXIS_NAMES
    fig, axes = plt.subplots(2, 3, figsize=(12.0, 6.5), dpi=100, sharex=True)
    rows = table.as_dicts()
    for j, name in enumerate(axes_names):
        data = [r for r in rows if r["axis"] == name]
        rate = np.array([r["rate_dps"] for r in data])
        ax = axes[0, j]
        ax.loglog(rate, [r["interval_1deg_ppm"] for r in data], "o-", ms=3, label="over 1 deg (exact)")
        ax.loglog(rate, [r["eq6_average_ppm"] for r in data], "s--", ms=3, label="Eq. 6 (jitter / 1 deg)")
        ax.loglog(rate, [r["instantaneous_ppm"] for r in data], "^:", ms=3, label="instantaneous (Eq. 5)")
        _goal_line(ax, goal_ppm, f"{goal_ppm:g} ppm goal")
        ax.set_title(f"{name} axis")
        ax.grid(True, which="both", alpha=0.3)
        if j == 0:
            ax.set_ylabel("rate stability, ppm")
            ax.legend(fontsize=7)
        bx = axes[1, j]
        bx.loglog(rate, [r["position_jitter_arcsec"] for r in data], "o-", ms=3, color="k")
        bx.grid(True, which="both", alpha=0.3)
        bx.set_xlabel("rate, deg/s")
        if j == 0:
            bx.set_ylabel("position jitter, arcsec rms")
    fig.suptitle("Rate and position stability against operating point (closed form, Table 4 budgets)")
    fig.tight_layout()
    return fig


def _goal_line(ax, goal: float, label: str) -> None:
    """The goal as a red line, inside the axes' range (a log axis that starts above it would
    hide it)."""
    ax.axhline(goal, color="r", lw=1, label=label)
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, goal / 1.5), max(hi, goal * 1.5))


def _rate_panel(ax, name: str, goal_ppm: float, first: bool) -> None:
    """One axis's panel of a Fig. 6 against rate: the goal line, title, grid, and on the first
    panel the y label and the legend."""
    _goal_line(ax, goal_ppm, f"{goal_ppm:g} ppm goal")
    ax.set_title(f"{name} axis")
    ax.set_xlabel("rate, deg/s")
    ax.grid(True, which="both", alpha=0.3)
    if first:
        ax.set_ylabel("rate stability over 1 deg, ppm")
        ax.legend(fontsize=7)


def fig6_limit(table: Table, goal_ppm: float = 1.0) -> Figure:
    """Fig. 6 with the limit: the design's loop and the limit of any LTI loop (1-deg interval
    rate stability, ppm) against rate (deg/s), log-log, one panel per axis in the table, and
    the goal line (Table 10: 1 ppm). Open markers: the limit is a lower bound there. Where the
    table has it, the limit with margins (the best loop that keeps them) too.

    Parameters
    ----------
    table : Table
        The sweep table.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    Figure
        The figure.
    """
    rows = table.as_dicts()
    names = [n for n in AXIS_NAMES if any(r["axis"] == n for r in rows)]
    fig, axes = plt.subplots(1, max(len(names), 1), figsize=(4.0 * max(len(names), 1), 3.8), dpi=100, squeeze=False)
    for j, name in enumerate(names):
        data = [r for r in rows if r["axis"] == name]
        rate = np.array([r["rate_dps"] for r in data])
        exact = np.array([bool(r["exact"]) for r in data])
        limit = np.array([r["limit_ppm"] for r in data])
        ax = axes[0, j]
        ax.loglog(rate, [r["tuned_ppm"] for r in data], "o-", ms=3, label="design's loop")
        ax.loglog(rate, limit, "-", color="C2", label="limit of any LTI loop")
        ax.loglog(rate[exact], limit[exact], "s", ms=3, color="C2", label="limit (exact)")
        ax.loglog(rate[~exact], limit[~exact], "s", ms=3, mfc="none", color="C2", label="limit (lower bound)")
        if "limit_margins_ppm" in data[0]:
            margins = [r["limit_margins_ppm"] for r in data]
            ax.loglog(rate, margins, "d-", ms=3, color="C1", label="best loop with margins")
        _rate_panel(ax, name, goal_ppm, first=j == 0)
    fig.suptitle("Fig. 6: the design's loop against the limit of any linear time-invariant loop")
    fig.tight_layout()
    return fig


def fig5(table: Table) -> Figure:
    """Fig. 5: autocorrelation of the rate process, simulated and closed form.

    Parameters
    ----------
    table : Table
        The autocorrelation table.

    Returns
    -------
    Figure
        The figure.
    """
    rows = table.as_dicts()
    lag = [r["lag_s"] for r in rows]
    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=110)
    ax.plot(lag, [r["simulated_ppm2"] for r in rows], lw=0.9, label="simulation (on-line autocorrelator)")
    ax.plot(lag, [r["closed_form_ppm2"] for r in rows], "--", lw=1.2, label="closed form")
    ax.set_xlabel("lag, s")
    ax.set_ylabel("R(lag) of rate error / rate^2, ppm^2")
    ax.set_title("Autocorrelation of the rate process at 1 rad/s")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def allan(table: Table) -> Figure:
    """The Allan deviation of the fractional rate against the averaging time (log-log).

    Parameters
    ----------
    table : Table
        The Allan table (:func:`~ttdesign.report.rate_tables.allan_table`).

    Returns
    -------
    Figure
        The figure.
    """
    rows = table.as_dicts()
    fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=110)
    ax.loglog([r["tau_s"] for r in rows], [r["allan_deviation_ppm"] for r in rows], "o-", ms=3)
    ax.set_xlabel("averaging time tau, s")
    ax.set_ylabel("Allan deviation of the rate, ppm")
    ax.set_title(table.title)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def calibration(inductosyn: Table, encoder: Table) -> Figure:
    """Inductosyn residual against reference points, and encoder error against heads.

    Parameters
    ----------
    inductosyn : Table
        The Inductosyn calibration table.
    encoder : Table
        The optical encoder table.

    Returns
    -------
    Figure
        The figure.
    """
    fig, (a, b) = plt.subplots(1, 2, figsize=(10.0, 4.0), dpi=110)
    rows = inductosyn.as_dicts()
    n = [r["reference_points"] for r in rows]
    a.loglog(n, [r["residual_rms_arcsec"] for r in rows], "o-", label="fitted residual, rms")
    a.loglog(n, [r["residual_peak_arcsec"] for r in rows], "s-", label="fitted residual, peak")
    a.loglog(n, [r["floor_rms_arcsec"] for r in rows], "k--", label="floor sigma sqrt(40/N)")
    a.axhline(rows[0]["long_term_stability_arcsec"], color="r", lw=1, label="long-term stability")
    a.set_xlabel("reference points N")
    a.set_ylabel("arcsec")
    a.set_title("Inductosyn: Eq. 10 fit against a divided circle")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=7)
    erows = encoder.as_dicts()
    b.semilogy(
        [r["heads"] for r in erows],
        [r["averaged_peak_arcsec"] for r in erows],
        "o-",
        label="systematic, peak",
    )
    b.axhline(0.05, color="r", lw=1, label="0.05 arcsec (paper, 32 heads)")
    b.set_xlabel("read heads")
    b.set_ylabel("arcsec")
    b.set_title("Optical encoder: multi-head averaging")
    b.grid(True, which="both", alpha=0.3)
    b.legend(fontsize=7)
    fig.tight_layout()
    return fig


def tuning_fig6(table: Table, goal_ppm: float = 1.0) -> Figure:
    """Fig. 6 for the baseline and the tuned loops: 1-deg rate stability against rate.

    Parameters
    ----------
    table : Table
        The sweep table.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    Figure
        The figure.
    """
    labels = [c[: -len("_interval_ppm")] for c in table.columns if c.endswith("_interval_ppm")]
    rows = table.as_dicts()
    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.8), dpi=100, sharey=True)
    styles = ["o-", "s--", "^:", "d-."]
    for j, name in enumerate(AXIS_NAMES):
        data = [r for r in rows if r["axis"] == name]
        rate = np.array([r["rate_dps"] for r in data])
        ax = axes[j]
        for k, label in enumerate(labels):
            words = label_words(label)
            ax.loglog(rate, [r[f"{label}_interval_ppm"] for r in data], styles[k % 4], ms=3, label=words)
        _rate_panel(ax, name, goal_ppm, first=j == 0)
    fig.suptitle("The design file's loop and the tuned loop (closed form)")
    fig.tight_layout()
    return fig


def montecarlo(histogram: Table, worst_case_arcsec: float, goal_arcsec: float) -> Figure:
    """Distribution of pointing error with random errors, against the certified worst case.

    Parameters
    ----------
    histogram : Table
        The histogram table.
    worst_case_arcsec : float
        Certified worst case (arcsec).
    goal_arcsec : float
        Goal (arcsec).

    Returns
    -------
    Figure
        The figure.
    """
    rows = histogram.as_dicts()
    lower = np.array([r["lower_arcsec"] for r in rows])
    upper = np.array([r["upper_arcsec"] for r in rows])
    counts = np.array([r["count"] for r in rows], dtype=float)
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=100)
    ax.bar(lower, counts / counts.sum(), width=upper - lower, align="edge", color="0.6", label="random errors")
    ax.axvline(worst_case_arcsec, color="k", lw=1.5, label=f"certified worst case {worst_case_arcsec:.4g}")
    ax.axvline(goal_arcsec, color="r", lw=1, ls="--", label=f"goal {goal_arcsec:g}")
    ax.set_xlabel("pointing error, arcsec")
    ax.set_ylabel("fraction of samples")
    ax.legend(fontsize=8)
    ax.set_title("Pointing error, errors and angles drawn at random (Eq. 1-4)")
    fig.tight_layout()
    return fig


def trades(tables: list[Table]) -> Figure:
    """Trade overview: certified pointing and worst 1-deg rate stability of each candidate.

    Parameters
    ----------
    tables : list[Table]
        The trade tables.

    Returns
    -------
    Figure
        The figure.
    """
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.0, 5.0), dpi=100)
    labels, pointing, rate = [], [], []
    for t in tables:
        if "pointing_worst_arcsec" in t.columns:
            for row in t.as_dicts():
                labels.append(f"{t.name.removeprefix('trade_')}: {row[t.columns[0]]}")
                pointing.append(float(row["pointing_worst_arcsec"]))
        key = next((c for c in t.columns if c.startswith("worst_interval_ppm")), None)
        if key is not None:
            for row in t.as_dicts():
                values = [float(v) for v in str(row[key]).split(" / ")]
                rate.append((f"{t.name.removeprefix('trade_')}: {row[t.columns[0]]}", values))
    y = np.arange(len(labels))
    ax.barh(y, pointing, color="0.5")
    ax.set_yticks(y, labels, fontsize=7)
    ax.set_xscale("log")
    ax.axvline(0.1, color="r", lw=1, label="0.1 arcsec goal")
    ax.set_xlabel("certified worst-case pointing error, arcsec")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=1, frameon=False)
    y = np.arange(len(rate))
    for j, (name, color) in enumerate((("outer", "C0"), ("middle", "C1"), ("inner", "C2"))):
        bx.barh(y + (j - 1) * 0.27, [v[j] for _, v in rate], height=0.27, color=color, label=name)
    bx.set_yticks(y, [n for n, _ in rate], fontsize=7)
    bx.set_xscale("log")
    bx.axvline(1.0, color="r", lw=1, label="1 ppm goal")
    bx.set_xlabel("predicted worst 1-deg rate stability over the sweep, ppm")
    # Below the axes: inside, the legend covers the bars.
    bx.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=4, frameon=False)
    fig.suptitle("Trade studies through the pointing and rate models (predictions)")
    fig.tight_layout()
    return fig


def summary_pointing(pointing: Mapping[str, Any]) -> Figure:
    """Key figure: the certified pointing worst case of the component errors (Eq. 1-4) as one
    bar split into each error's share, against the goal (arcsec).

    Parameters
    ----------
    pointing : Mapping[str, Any]
        The pointing summary (arcsec).

    Returns
    -------
    Figure
        The figure.
    """
    total = pointing["max_average_pointing_error_arcsec"]
    goal = pointing["goal_arcsec"]
    fig, ax = plt.subplots(figsize=KEY_FIGURE_SIZE, dpi=100)
    left = 0.0
    colors = {"encoder": "C0", "orthogonality": "C3", "wobble": "C4"}
    for kind, shares in pointing["contribution_fraction"].items():
        for axis, share, alpha in zip(AXIS_NAMES, shares, (1.0, 0.7, 0.45), strict=True):
            width = total * share
            ax.barh(0, width, left=left, height=0.6, color=colors.get(kind, "0.5"), alpha=alpha, edgecolor="white")
            if width > 0.06 * max(total, goal):
                ax.text(left + width / 2, 0, axis[0], ha="center", va="center", fontsize=7, color="white")
            left += width
        ax.barh(0, 0, color=colors.get(kind, "0.5"), label=kind)
    ax.axvline(goal, color="r", lw=1.5, label=f"goal {goal:g}")
    ax.set_xlim(0, 1.15 * max(total, goal))
    ax.set_ylim(-0.45, 1.2)
    ax.set_yticks([])
    ax.set_xlabel("worst pointing error, arcsec")
    angles = ", ".join(f"{a[0]} {v:.1f}°" for a, v in pointing["worst_case_angles_deg"].items())
    ax.set_title(f"Pointing: worst case {total:.3g} arcsec\nat {angles}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", ncol=4, handlelength=1.2, columnspacing=0.8)
    fig.tight_layout()
    return fig


def summary_rate_by_axis(curves: Sequence[RateCurve], goal_ppm: float = 1.0) -> Figure:
    """Key figure: the worst 1-deg rate stability of each axis, per loop (the design's, the
    tuned), with the rate and dominant source of the worst point.

    Parameters
    ----------
    curves : Sequence[RateCurve]
        Each loop's curve per axis.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    Figure
        The figure.
    """
    labels = list(dict.fromkeys(c.label for c in curves))
    axes = list(dict.fromkeys(c.axis for c in curves))
    fig, ax = plt.subplots(figsize=KEY_FIGURE_SIZE, dpi=100)
    width = 0.8 / max(len(labels), 1)
    for k, label in enumerate(labels):
        for j, axis in enumerate(axes):
            curve = next(c for c in curves if c.label == label and c.axis == axis)
            ppm, points = curve.worst
            x = j + (k - (len(labels) - 1) / 2) * width
            last = k == len(labels) - 1
            ax.bar(x, ppm, width=width * 0.9, color=_AXIS_COLORS.get(axis, "0.5"), alpha=1.0 if last else 0.35)
            if last:
                where = "\n".join(f"{rate:.3g} deg/s\n{dominant}" for rate, dominant in points)
                ax.text(x, ppm * 1.08, where, ha="center", va="bottom", fontsize=7)
    ax.set_yscale("log")
    _goal_line(ax, goal_ppm, f"{goal_ppm:g} ppm goal")
    ax.set_ylim(top=ax.get_ylim()[1] * 3)
    ax.set_xticks(range(len(axes)), [f"{a} axis" for a in axes])
    ax.set_ylabel("worst 1-deg rate stability, ppm")
    shown = " (pale), ".join(labels) if len(labels) > 1 else labels[0]
    ax.set_title(f"Worst rate stability by axis\n{shown}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def summary_fig6(curves: Sequence[RateCurve], goal_ppm: float = 1.0) -> Figure:
    """Key figure: Fig. 6 in one panel, the 1-deg rate stability against rate for each axis
    (the last loop solid, an earlier one dashed).

    Parameters
    ----------
    curves : Sequence[RateCurve]
        Each loop's curve per axis.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    Figure
        The figure.
    """
    labels = list(dict.fromkeys(c.label for c in curves))
    fig, ax = plt.subplots(figsize=KEY_FIGURE_SIZE, dpi=100)
    for c in curves:
        last = c.label == labels[-1]
        ax.loglog(
            c.rates_dps,
            c.ppm,
            "-" if last else "--",
            color=_AXIS_COLORS.get(c.axis, "0.5"),
            lw=1.6 if last else 0.8,
            alpha=1.0 if last else 0.5,
            label=c.axis if last else None,
        )
    _goal_line(ax, goal_ppm, f"{goal_ppm:g} ppm")
    ax.set_xlabel("rate, deg/s")
    ax.set_ylabel("rate stability over 1 deg, ppm")
    dashed = f"; {labels[0]} dashed" if len(labels) > 1 else ""
    ax.set_title(f"Fig. 6: {labels[-1]}{dashed}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def synthesis_front(front: Table, chosen_cost: float, goal_ppm: float = 1.0) -> Figure:
    """Pareto front of the synthesis: cost against the worst 1-deg rate stability, coloured by
    the certified pointing error; the chosen design and the Table 10 line marked.

    Parameters
    ----------
    front : Table
        The front table.
    chosen_cost : float
        The chosen design's cost.
    goal_ppm : float
        Goal (ppm).

    Returns
    -------
    Figure
        The figure.
    """
    cost = np.array(front.column("cost"), dtype=float)
    ppm = np.array(front.column("worst_rate_ppm"), dtype=float)
    arcsec = np.array(front.column("pointing_arcsec"), dtype=float)
    fig, ax = plt.subplots(figsize=(7.0, 4.4), dpi=110)
    points = ax.scatter(ppm, cost, c=arcsec, cmap="viridis", s=22, zorder=3)
    fig.colorbar(points, ax=ax, label="pointing worst case, arcsec")
    ax.axvline(goal_ppm, color="k", ls=":", lw=1, label=f"Table 10: {goal_ppm:g} ppm")
    ax.axhline(chosen_cost, color="tab:red", ls="--", lw=1, label=f"chosen: cost {chosen_cost:.4g}")
    ax.set_xlabel("worst 1-deg interval rate stability, ppm")
    ax.set_ylabel("relative cost")
    ax.set_title("Synthesis: cost against rate stability (Pareto front)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
