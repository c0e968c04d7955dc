"""The report's pipeline: the sections' cache, the phases (the loop, then the design state's
sections, on the pool or a Dask scheduler), and writing the results (tables as CSV and
Markdown, figures as PNG and SVG, JSON), always atomically.

Files are first written to a temporary sibling and renamed into place, and a whole output
folder is assembled in a temporary folder and committed by renames
(:mod:`ttdesign.report.outputs`), so an interrupted or failed run never leaves a half-written
file or report behind, and no command replaces a folder or file that ttdesign did not write.
"""

from __future__ import annotations

import copy
import dataclasses
import io
import json
import pickle
import sys
import time
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.layout_engine import PlaceHolderLayoutEngine
from tqdm import tqdm

from ttdesign import __version__
from ttdesign.analysis.limit import AxisLimit
from ttdesign.analysis.parallel import TaskPool
from ttdesign.analysis.rate_stability import RateAnalyzer
from ttdesign.analysis.simulate import rate_commands
from ttdesign.design import Design, design_to_dict, to_toml
from ttdesign.design.paper import reference
from ttdesign.models.diagram import build_table_diagram
from ttdesign.models.params import table_model
from ttdesign.optimization.synthesis import Synthesis
from ttdesign.optimization.tuning import tuned_design
from ttdesign.report import browser, plots, render, scene, sections
from ttdesign.report.budget_tables import budget_tables
from ttdesign.report.calibration_tables import encoder_table, inductosyn_table
from ttdesign.report.datasheet import configuration_table, datasheet_table10
from ttdesign.report.document import PAGE_ORDER, build_page, scene_words
from ttdesign.report.graphviz import diagram_svg
from ttdesign.report.limit_tables import FIGURE_NAME as LIMIT_FIGURE
from ttdesign.report.limit_tables import limit_table
from ttdesign.report.outputs import (
    atomic_write,
    check_cache_folder,
    check_output_folder,
    mark_cache_folder,
    output_folder,
)
from ttdesign.report.pointing_tables import pointing_tables
from ttdesign.report.rate_tables import (
    aliasing_table,
    allan_table,
    fig5_table,
    sweep_results,
    sweep_table,
    sweep_verdict,
    table2_check,
)
from ttdesign.report.results import SectionResult, curves
from ttdesign.report.sections import SECTIONS, todays_tables
from ttdesign.report.strict_json import json_text
from ttdesign.report.summary import build_summary, fixes_record
from ttdesign.report.synthesis_tables import synthesis_tables
from ttdesign.report.tables import Table
from ttdesign.report.trades import trade_tables
from ttdesign.report.tuning_tables import comparison_table, tune_both_estimators, tuning_table, verdict

__all__ = [
    "write_limit",
    "DIAGRAM_MARK",
    "atomic_write",
    "npz_bytes",
    "output_folder",
    "write_diagram_svg",
    "figure_bytes",
    "write_figure",
    "write_json",
    "write_pointing_study",
    "write_table",
]


def write_table(folder: Path, table: Table) -> list[Path]:
    """``<name>.csv`` and ``<name>.md`` of ``table`` in ``folder``.

    Parameters
    ----------
    folder : Path
        Output folder.
    table : Table
        The table.

    Returns
    -------
    list[Path]
        The files.
    """
    return [
        atomic_write(folder / f"{table.name}.csv", table.to_csv()),
        atomic_write(folder / f"{table.name}.md", table.to_markdown()),
    ]


#: The same figure gives the same SVG bytes: matplotlib's element ids are hashes salted by this
#: (a random salt by default), and the SVG carries no date.
_SVG_RC: dict[Any, Any] = {"svg.hashsalt": "ttdesign"}


def figure_bytes(fig: Figure, formats: tuple[str, ...] = ("png", "svg")) -> dict[str, bytes]:
    """``fig`` drawn in each of ``formats`` (the same figure always gives the same bytes), and
    closed.

    Parameters
    ----------
    fig : Figure
        The figure.
    formats : tuple[str, ...]
        Extensions (matplotlib's format names).

    Returns
    -------
    dict[str, bytes]
        The file's bytes per format.
    """

    out = {}
    # ``tight_layout()`` leaves matplotlib's placeholder layout engine on the figure, and for a
    # figure with an engine ``savefig`` first draws the whole figure without output (to run
    # the engine) before the draw it saves: a third of the time of every file. The layout is
    # final here, so the figure goes without an engine (the same bytes: tests/test_determinism.py).
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        fig.set_layout_engine(None)
    try:
        for ext in formats:
            buffer = io.BytesIO()
            with matplotlib.rc_context(_SVG_RC):
                fig.savefig(buffer, format=ext, metadata={"Date": None} if ext == "svg" else None)
            out[ext] = buffer.getvalue()
    finally:
        plt.close(fig)
    return out


def write_figure(folder: Path, name: str, fig: Figure, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Save ``fig`` as ``<name>.png`` and ``<name>.svg`` in ``folder`` and close it (the same
    figure always gives the same bytes).

    Parameters
    ----------
    folder : Path
        Output folder.
    name : str
        File name without extension.
    fig : Figure
        The figure.
    formats : tuple[str, ...]
        Extensions.

    Returns
    -------
    list[Path]
        The files.
    """

    return [atomic_write(folder / f"{name}.{ext}", data) for ext, data in figure_bytes(fig, formats).items()]


def write_json(path: Path, data: Any) -> Path:
    """``data`` as strict JSON (:func:`json_text`) at ``path``.

    Parameters
    ----------
    path : Path
        Output file.
    data : Any
        Plain data.

    Returns
    -------
    Path
        The file.
    """
    return atomic_write(path, json_text(data))


def _write_study(out: str | Path, tables, figures: dict[str, Figure], texts: dict[str, str]) -> Path:
    """A study folder: the CSV and Markdown of every table, the figures, and text files
    (summaries in Markdown, design files) by name."""
    with output_folder(out) as tmp:
        for t in tables:
            write_table(tmp, t)
        for name, fig in figures.items():
            write_figure(tmp, name, fig)
        for name, text in texts.items():
            atomic_write(tmp / name, text)
    return Path(out)


def write_pointing_study(design: Design, out: str | Path) -> Path:
    """The pointing study (Table 3, Fig. 3, Table 1, Table 10 budget) into folder ``out``.

    Parameters
    ----------
    design : Design
        The design.
    out : str | Path
        Output folder.

    Returns
    -------
    Path
        The folder.
    """

    tables = pointing_tables(design)
    figure = plots.fig3(tables["fig3_series"], tables["fig3_slopes"], reference()["fig3"]["slope_arcsec_per_arcsec"])
    summary = [f"# Pointing study: {design.name}", ""]
    for name in ("table3", "fig3_slopes", "table1", "table10_pointing"):
        summary.append(tables[name].to_markdown())
    summary.append("![Fig. 3](fig3.png)\n")
    texts = {"pointing_study.md": "\n".join(summary), "design.toml": to_toml(design_to_dict(design))}
    return _write_study(out, tables.values(), {"fig3": figure}, texts)


#: The comment that marks a Diagram SVG as ttdesign's (``ttdesign diagram --svg`` replaces only such a file).
DIAGRAM_MARK = b"<!-- written by ttdesign: the Drake Diagram of the three-axis table -->"


def write_diagram_svg(diagram, path: str | Path, max_depth: int = 2) -> Path:
    """Write the Diagram as SVG (:func:`ttdesign.report.graphviz.diagram_svg`: Graphviz in
    WebAssembly, in process; the same Diagram always gives the same bytes), marked as
    ttdesign's (:data:`DIAGRAM_MARK`, after the XML declaration).

    Parameters
    ----------
    diagram : pydrake.systems.framework.Diagram
        The Diagram.
    path : str | Path
        Output file.
    max_depth : int
        Depth of subdiagrams drawn.

    Returns
    -------
    Path
        The file.
    """
    svg = diagram_svg(diagram, max_depth)
    head, sep, rest = svg.partition(b"\n")
    marked = head + sep + DIAGRAM_MARK + b"\n" + rest if head.startswith(b"<?xml") else DIAGRAM_MARK + b"\n" + svg
    return atomic_write(path, marked)


def npz_bytes(arrays: Mapping[str, Any]) -> bytes:
    """The arrays as a compressed NPZ (what :func:`numpy.savez_compressed` writes, read by
    :func:`numpy.load`), with a fixed date on every member so the same arrays give the same
    bytes.

    Parameters
    ----------
    arrays : Mapping[str, Any]
        The arrays by name.

    Returns
    -------
    bytes
        The NPZ file's bytes.
    """

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
    return buffer.getvalue()


def write_simulation(result, out: str | Path) -> Path:
    """The logged signals of a simulation as NPZ and CSV, and a plot, into folder ``out``."""

    with output_folder(out) as tmp:
        atomic_write(tmp / "signals.npz", npz_bytes({"time": result.time, **result.signals}))
        atomic_write(tmp / "signals.csv", plots.simulation_csv(result))
        write_figure(tmp, "simulation", plots.simulation(result))
        write_json(
            tmp / "run.json",
            {"seed": result.seed, "rates_rad_per_s": list(result.rates), "samples": int(result.time.size)},
        )
    return Path(out)


def write_sweep(design: Design, out: str | Path) -> Path:
    """Fig. 6 (the closed-form sweep), its verdict, the aliasing and Table 2 tables into ``out``."""

    analyzer = RateAnalyzer(design)
    results = sweep_results(design, analyzer)
    table = sweep_table(results)
    table.notes = sweep_verdict(results)
    tables = [table, aliasing_table(design), table2_check(results, design)]
    markdown = "\n".join(t.to_markdown() for t in tables) + "\n![Fig. 6](fig6.png)\n"
    return _write_study(out, tables, {"fig6": plots.fig6(table)}, {"sweep.md": markdown})


def write_fig5(design: Design, out: str | Path, duration: float = 20.0, seed: int | None = None) -> Path:
    """Fig. 5 (simulated and closed-form autocorrelation at 1 rad/s) and the Allan deviation."""

    analyzer = RateAnalyzer(design)
    table, summary = fig5_table(design, duration=duration, seed=seed, analyzer=analyzer)
    adev = allan_table(analyzer.analyze(2, 1.0))
    return _write_study(
        out,
        (table, summary, adev),
        {"fig5": plots.fig5(table), "allan": plots.allan(adev)},
        {"fig5.md": summary.to_markdown() + adev.to_markdown() + "\n![Fig. 5](fig5.png)\n"},
    )


def write_calibration(design: Design, out: str | Path, seed: int = 0) -> Path:
    """The Inductosyn and optical-encoder calibration tables and the residual plot."""

    tables = [inductosyn_table(design, seed=seed), encoder_table(design)]
    markdown = "\n".join(t.to_markdown() for t in tables) + "\n![](calibration.png)\n"
    return _write_study(out, tables, {"calibration": plots.calibration(*tables)}, {"calibration.md": markdown})


def write_budget(design: Design, out: str | Path) -> Path:
    """Pointing allocations (equal difficulty, cost) and the rate allocation, as tables."""

    tables = budget_tables(design)
    return _write_study(out, tables, {}, {"budget.md": "\n".join(t.to_markdown() for t in tables)})


def write_tuning(design: Design, out: str | Path, max_iterations: int | None = None, progress=None) -> Path:
    """The tuning study into ``out``: the tuned loops for both estimators, Fig. 6 of the
    baseline and the tuned loops with the dominant source at each rate, and the tuned designs."""

    tuned = tune_both_estimators(design, max_iterations, progress)
    summary = tuning_table([r for results, _ in tuned.values() for r in results])
    designs = {"baseline": design} | {f"tuned_{kind}": d for kind, (_, d) in tuned.items()}
    comparison = comparison_table(designs)
    comparison.notes = verdict(comparison)
    texts = {f"tuned_{kind}.toml": to_toml(design_to_dict(d)) for kind, (_, d) in tuned.items()}
    texts["tuning.md"] = (
        summary.to_markdown() + "\n" + comparison.to_markdown() + "\n![Fig. 6, tuned](tuning_fig6.png)\n"
    )
    return _write_study(out, (summary, comparison), {"tuning_fig6": plots.tuning_fig6(comparison)}, texts)


# -- the design report (ttdesign report) -----------------------------------------------------

#: The sections a report computes: those the page shows, in its reading order.
REPORT_ORDER = PAGE_ORDER
#: The caption of the trades' overview figure (drawn from every trade's table).
TRADES_CAPTION = "The trades through the pointing and rate models"
#: Longest sections first, so the pool is not left waiting on one at the end.
_SUBMIT_FIRST = (
    "tuning_outer",
    "tuning_inner",
    "tuning_middle",
    "trade_transmission",
    "trade_transducers",
    "budget",
    "scene",
    "fig5",
    "trade_actuators",
)


def _key_figures(results: dict) -> dict[str, Figure]:
    """The summary's three figures, of the verdict's numbers: the pointing worst case, the worst
    predicted 1-deg rate stability by axis, and the predicted Fig. 6 (the state's loop, the
    component models' disturbances)."""
    data = results["compliance"].data
    predicted = curves(data.predicted_rates, "predicted")
    return {
        "summary_pointing": plots.summary_pointing(data.pointing),
        "summary_rate_by_axis": plots.summary_rate_by_axis(predicted),
        "summary_fig6": plots.summary_fig6(predicted),
    }


class _Cache:
    """Section results on disk, keyed by the section's options, the code, and the values of
    the design keys the section read when it ran (recorded, :func:`sections.run_task`).

    ``<name>-<base>.keys.json`` lists the key sets that section ``name`` read in earlier runs
    with the same options and code (a section reads other keys for another design, e.g. the
    other sensor's); ``<name>-<base>-<digest>.pkl`` holds the result for one set of values."""

    #: Key sets remembered per section and options.
    KEEP = 8

    def __init__(self, folder: Path, data: dict, fingerprint: str) -> None:

        self.folder, self.data, self.fingerprint = folder, data, fingerprint
        self.failed = False
        mark_cache_folder(folder)

    def _base(self, name: str, options: dict) -> str:

        return f"{name}-{sections.cache_base(name, options, self.fingerprint)}"

    def _index(self, base: str) -> list[list[str]]:
        try:
            index = json.loads((self.folder / f"{base}.keys.json").read_text())
        except (OSError, ValueError):
            return []
        return [keys for keys in index if isinstance(keys, list)] if isinstance(index, list) else []

    def load(self, name: str, options: dict):
        """The cached result of section ``name``, or None."""

        base = self._base(name, options)
        for keys in self._index(base):
            path = self.folder / f"{base}-{sections.reads_digest(keys, self.data)}.pkl"
            try:
                return pickle.loads(path.read_bytes())
            except FileNotFoundError:
                continue
            except Exception:  # a stale or truncated entry is recomputed
                continue
        return None

    def for_design(self, data: dict) -> _Cache:
        """The same cache, keyed by the values of another design table (the design state)."""
        other = copy.copy(self)
        other.data = data
        return other

    def store(self, name: str, options: dict, reads: tuple[str, ...], payload: bytes) -> None:
        """Keep a result (``payload``, pickled) under the values of the keys it read."""

        if self.failed:
            return
        base = self._base(name, options)
        index = [list(reads)] + [keys for keys in self._index(base) if keys != list(reads)]
        try:
            atomic_write(self.folder / f"{base}-{sections.reads_digest(reads, self.data)}.pkl", payload)
            atomic_write(self.folder / f"{base}.keys.json", json.dumps(index[: self.KEEP]) + "\n")
        except OSError as exc:  # the cache only saves time: the report goes on without it
            self.failed = True
            print(f"ttdesign: warning: result cache {self.folder} not written ({exc.strerror or exc})", file=sys.stderr)


def _order(names: list[str]) -> list[str]:
    return sorted(names, key=lambda n: _SUBMIT_FIRST.index(n) if n in _SUBMIT_FIRST else len(_SUBMIT_FIRST))


def _run_phase(phase, data, options, cache, results, done, pool: TaskPool, bar) -> None:
    """Run the sections ``phase`` (from ``cache`` where it has them) into ``results``; note each
    as computed or cached in ``done``."""

    todo = []
    for name in _order(phase):
        hit = cache.load(name, options[name]) if cache is not None else None
        if hit is not None:
            results[name] = hit
            done["cached"].append(name)
            bar.update(1)
        else:
            todo.append(name)
    tasks = [(name, data, options[name]) for name in todo]
    for i, (reads, payload) in pool.iter(sections.run_task, tasks):
        name = todo[i]
        results[name] = pickle.loads(payload)
        done["computed"].append(name)
        if cache is not None:
            cache.store(name, options[name], reads, payload)
        bar.set_postfix_str(name)
        bar.update(1)


def _compute_sections(design, names, tune, options, cache, pool: TaskPool, bar) -> tuple[dict, dict, Design]:
    """Every section's result, which were computed and which came from the cache, and the
    design state the report judges.

    The three axes are tuned side by side with the sections that need no loop (stage
    ``design``); the design state is then the design with the tuned loops (the file's with
    ``tune=False``), and every other section (stage ``state``) is computed on it."""

    data = design_to_dict(design)
    results: dict[str, Any] = {}
    done: dict[str, list[str]] = {"computed": [], "cached": []}
    first = [n for n in names if sections.SECTIONS[n].stage == "design"]
    first += list(sections.TUNING_SECTIONS) if tune else []
    _run_phase(first, data, options, cache, results, done, pool, bar)
    state = _state(design, data, results, options, tune)
    late = [n for n in names if sections.SECTIONS[n].stage == "state"]
    state_cache = cache.for_design(design_to_dict(state)) if cache is not None else None
    _run_phase(late, design_to_dict(state), options, state_cache, results, done, pool, bar)
    if tune:
        results["tuning"] = _tuning_result(results)
    # In the report's order, not the order the workers finished in (it varies from run to run).
    rank = {n: i for i, n in enumerate((*names, *sections.TUNING_SECTIONS))}
    done = {key: sorted(taken, key=rank.__getitem__) for key, taken in done.items()}
    return {n: results[n] for n in names}, done, state


def _state(design: Design, data: dict, results: dict, options: dict, tune: bool) -> Design:
    """The design state the late sections judge (the tuned loops, or the file's), with the
    options that say so."""
    state = design
    if tune:
        axis_results = [results[n].data.tuning for n in sections.TUNING_SECTIONS]
        state = tuned_design(design, axis_results)
        options["tuning"] = {"file_loops": {k: data[k] for k in ("servo", "estimator")}}
    options["compliance"] = {"loop": _loop_words(results, tune)}
    return state


def _loop_words(results: dict, tune: bool) -> str:
    """Which loop the design state has, in words (the page says it once, at the top)."""
    if not tune:
        return "the design file's loop (not tuned: --no-tune)"
    untuned = [n for n in sections.TUNING_SECTIONS if results[n].data.tuning is None]
    failed = [n.removeprefix("tuning_") for n in untuned if results[n].data.reason != sections.YOULA_KEPT]
    filtered = [n.removeprefix("tuning_") for n in untuned if results[n].data.reason == sections.YOULA_KEPT]
    kept = f", the {' and '.join(failed)} axis as in the design file (no loop met the margins)" if failed else ""
    if filtered:
        kept += f", the {' and '.join(filtered)} axis as in the design file with its Youla filters"
    return "the tuned loop" + kept


def _tuning_result(results: dict):
    """The tuning section: the table of the three tuned axes before the tuned Fig. 6."""

    tuned_axes = [results[n].data.tuning for n in sections.TUNING_SECTIONS]
    table = tuning_table([r for r in tuned_axes if r is not None])
    table.notes += [
        f"{n.removeprefix('tuning_')} axis not tuned: {results[n].data.reason}"
        for n in sections.TUNING_SECTIONS
        if results[n].data.tuning is None
    ]
    kinds = ", ".join(sorted({r.kind.replace("_", "-") for r in tuned_axes if r is not None})) or "no"
    table.notes.append(f"Each axis tuned with the other axes at the design's loops ({kinds} estimator).")
    return SectionResult([table, *results["tuning"].tables], results["tuning"].data)


#: The 3D page of the report.
SCENE_FILE = "table3d.html"


def _write_scene(tmp: Path, design: Design, results: dict) -> tuple[str | None, str | None]:
    """The 3D page (Meshcat) into ``tmp``: its file name, or None and why not."""
    if "scene" not in results:
        return None, None
    data = results["scene"].data
    animation = scene.report_animation(data.worst_angles, data.time, data.angles, scene_words(data))
    try:
        html = scene.animation_html(design, animation, f"{design.name}: the table in 3D")
    except RuntimeError as exc:  # Meshcat could not open its local port, or the SDF would not load
        return None, f"3D page not written ({' '.join(str(exc).split())[:200]})"
    atomic_write(tmp / SCENE_FILE, html)
    return SCENE_FILE, None


def _write_pdf(tmp: Path) -> str | None:
    """``report.pdf`` printed from ``tmp/report.html`` by headless Chromium; None, or why not."""
    if browser.find_chromium() is None:
        return "no Chromium found (install Debian's chromium or set TTDESIGN_CHROMIUM)"
    try:
        atomic_write(tmp / "report.pdf", browser.print_to_pdf(tmp / "report.html"))
    except browser.BrowserError as exc:
        return str(exc)
    return None


def _links(scene_file: str | None, pdf: bool) -> list[tuple[str, str]]:
    links = [("3D view", scene_file)] if scene_file else []
    links += [("PDF", "report.pdf")] if pdf else []
    return [*links, ("Markdown", "report.md"), ("design.toml", "design.toml"), ("summary.json", "summary.json")]


def _draw_task(task: tuple) -> list[tuple[str, str, dict[str, bytes]]]:
    """The figures of one drawing task (a worker's): a section's, the trades' overview or the
    summary's key figures, each as ``(name, caption, {format: bytes})``."""
    kind, name, design, results = task
    if kind == "section":
        figures = sections.SECTIONS[name].figures(results[name], design)
    elif kind == "trades":
        figures = {"trades": (plots.trades([t for n in name for t in results[n].tables]), TRADES_CAPTION)}
    else:
        figures = {fig_name: (fig, "") for fig_name, fig in _key_figures(results).items()}
    return [(fig_name, caption, figure_bytes(fig)) for fig_name, (fig, caption) in figures.items()]


def _draw_tasks(design: Design, results: dict) -> list[tuple]:
    """Every figure of the report as drawing tasks, in page order, each with only the results
    it draws (what a worker is sent)."""
    tasks: list[tuple] = [("section", n, design, {n: r}) for n, r in results.items() if sections.SECTIONS[n].draws]
    trade_names = [n for n in results if n.startswith("trade_")]
    if trade_names:  # one overview of every trade, after the last trade section
        tasks.append(("trades", tuple(trade_names), design, {n: results[n] for n in trade_names}))
    tasks.append(("key", "", design, {"compliance": results["compliance"]}))
    return tasks


def _write_report_files(
    tmp: Path,
    design: Design,
    results: dict,
    meta: dict,
    pdf: bool,
    synthesis: Mapping[str, Any] | None,
    pool: TaskPool,
) -> dict:
    """The report's files into ``tmp``: tables, figures (drawn on ``pool`` while this process
    writes the rest), the Diagram, the 3D page, HTML, Markdown, design, and the PDF when asked;
    returns notes for the summary (what was not written and why)."""

    tasks = _draw_tasks(design, results)
    drawing = pool.iter(_draw_task, tasks)
    for result in results.values():
        for table in result.tables:
            write_table(tmp, table)
    table = build_table_diagram(table_model(design), rate_commands(design, [0.0, 0.0, 0.0]), "simulate")
    diagram_name = write_diagram_svg(table.diagram, tmp / "diagram.svg").name
    # The page shows one axis servo (Fig. 4) at its natural size, readable; the whole table's
    # Diagram is linked.
    axis_name = write_diagram_svg(table.axes[2].diagram, tmp / "diagram_axis.svg", max_depth=1).name
    scene_file, scene_note = _write_scene(tmp, design, results)
    summary = build_summary(design, results, synthesis)
    line = (
        f"ttdesign {meta['version']} · {len(meta['computed'])} sections computed, {len(meta['cached'])} from the"
        f" cache · Monte Carlo: seed {meta['montecarlo_seed']}, {meta['montecarlo_samples']} samples"
    )

    sheet = [configuration_table(design), datasheet_table10(results["compliance"].data.lines)]
    for table in sheet:
        write_table(tmp, table)
    drawn: dict[int, list[tuple[str, str, dict[str, bytes]]]] = dict(drawing)
    figures: dict[str, list[tuple[str, str]]] = {}
    trades_after = next((n for n in reversed(results) if n.startswith("trade_")), "")
    for i, task in enumerate(tasks):  # in page order, whichever finished first
        kind, name = task[0], task[1]
        for fig_name, caption, data in drawn[i]:
            for ext, payload in data.items():
                atomic_write(tmp / f"{fig_name}.{ext}", payload)
            if kind != "key":
                figures.setdefault(name if kind == "section" else trades_after, []).append((fig_name, caption))

    def pages(with_pdf: bool) -> None:
        links = _links(scene_file, with_pdf)
        diagrams = (axis_name, diagram_name)
        page = build_page(design.name, line, summary, results, figures, links, diagrams, scene_file, sheet)
        atomic_write(tmp / "report.html", render.page_html(page))
        atomic_write(tmp / "report.md", render.page_markdown(page))

    pages(pdf)
    pdf_note = _write_pdf(tmp) if pdf else None
    if pdf_note is not None:  # no dangling link to a PDF that is not there
        pages(False)
    atomic_write(tmp / "design.toml", to_toml(design_to_dict(design)))
    shortfalls = [dataclasses.asdict(x) for x in summary.shortfalls]
    return {
        "verdict": summary.verdict,
        "loop": summary.loop,
        "shortfalls": shortfalls,
        "scene": scene_file,
        "scene_note": scene_note,
        "pdf_note": pdf_note,
    }


def write_report(
    design: Design,
    out: str | Path,
    cache_dir: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    tune: bool = True,
    progress: bool = True,
    montecarlo_samples: int | None = None,
    montecarlo_seed: int | None = None,
    scene3d: bool = True,
    pdf: bool = False,
    synthesis: Mapping[str, Any] | None = None,
) -> tuple[Path, dict]:
    """The design report into folder ``out``: ``report.html`` and ``report.md`` (the summary
    first), the CSV and Markdown of every table, the figures (PNG, SVG), the Diagram SVG, the
    3D page ``table3d.html`` (``scene3d``), ``report.pdf`` (``pdf``, through headless
    Chromium) and the design.

    Sections run on a local process pool (``workers``, default the CPUs) or on the Dask
    scheduler at ``scheduler``; each result is cached in ``cache_dir`` under a key of the
    values of the design keys it read (recorded while it ran), its options and the code, and
    reused when they are unchanged (``cache_dir=None``: no cache). ``out`` and ``cache_dir``
    are checked before any work (:mod:`ttdesign.report.outputs`); the folder is assembled in a
    temporary folder and committed by renames. ``synthesis``: ``ttdesign synthesize``'s
    ``summary.json`` for this design (parsed); the summary then shows, per failing line, the
    cheapest change that fixes it instead of what binds it. Returns the folder and a summary
    (sections computed and cached, seconds, the verdict, and ``pdf_note`` / ``scene_note``:
    why a PDF or 3D page asked for was not written).
    """

    start = time.perf_counter()
    check_output_folder(out)
    cache_folder = check_cache_folder(cache_dir) if cache_dir is not None else None
    samples = sections.MONTE_CARLO_SAMPLES if montecarlo_samples is None else montecarlo_samples
    seed = sections.MONTE_CARLO_SEED if montecarlo_seed is None else montecarlo_seed
    options: dict[str, dict] = {name: {} for name in (*REPORT_ORDER, *sections.TUNING_SECTIONS)}
    options["montecarlo"] = {"samples": samples, "seed": seed}
    names = [n for n in REPORT_ORDER if (n != "tuning" or tune) and (n != "scene" or scene3d)]
    total = len(names) + (len(sections.TUNING_SECTIONS) if tune else 0) + 1
    # Tasks, not page sections: each axis's tuning is one, and so is the writing of the files.
    bar = tqdm(total=total, desc="ttdesign report", unit="task", file=sys.stderr, disable=not progress)
    try:
        cache = _Cache(cache_folder, design_to_dict(design), sections.code_fingerprint()) if cache_folder else None
        # One set of workers for both stages and the figures: each process imports once.
        with TaskPool(scheduler, workers) as pool, output_folder(out) as tmp:
            results, done, state = _compute_sections(design, names, tune, options, cache, pool, bar)
            meta = {"version": __version__, "montecarlo_seed": seed, "montecarlo_samples": samples, **done}
            notes = _write_report_files(tmp, state, results, meta, pdf, synthesis, pool)
            summary = {
                "design": design.name,
                "verdict": notes["verdict"],
                "loop": notes["loop"],
                "shortfalls": notes["shortfalls"],
                "computed": done["computed"],
                "cached": done["cached"],
                "seconds": round(time.perf_counter() - start, 2),
                "montecarlo": {"seed": seed, "samples": samples},
                "compliance": [dataclasses.asdict(ln) for ln in results["compliance"].data.lines],
                "fixes": fixes_record(results["compliance"].data.fixes),
                "files": {"scene": notes["scene"], "pdf": "report.pdf" if pdf and notes["pdf_note"] is None else None},
                "pdf_note": notes["pdf_note"],
                "scene_note": notes["scene_note"],
            }
            write_json(tmp / "summary.json", summary)
            bar.update(1)
    finally:
        bar.close()
    return Path(out), summary


def write_trades(design: Design, out: str | Path) -> Path:
    """The trade tables (Tables 1, 2, 5-8) and their overview figure into folder ``out``."""

    tables = trade_tables(design, todays_tables())
    markdown = "\n".join(t.to_markdown() for t in tables) + "\n![trades](trades.png)\n"
    return _write_study(out, tables, {"trades": plots.trades(tables)}, {"trades.md": markdown})


def write_montecarlo(
    design: Design, out: str | Path, samples: int, seed: int, scheduler: str | None = None, workers: int | None = None
) -> Path:
    """The Monte Carlo pointing study (random errors and angles against the certified worst case):
    the report's section, on the local pool (``workers``) or the Dask ``scheduler``."""

    result = SECTIONS["montecarlo"].compute(design, samples=samples, seed=seed, scheduler=scheduler, workers=workers)
    figures = {stem: fig for stem, (fig, _) in SECTIONS["montecarlo"].figures(result, design).items()}
    return _write_study(out, result.tables, figures, {})


#: The first line of a design file the synthesis writes.
SYNTHESIZED_MARK = "# written by ttdesign synthesize"


def write_synthesis(syn: Synthesis, out: str | Path) -> Path:
    """The synthesis into folder ``out``: ``design.toml`` (the synthesized design, loadable
    with ``--design``), the changes with their costs, its Table 10 compliance, the candidates
    tuned, the Pareto front (CSV, Markdown, plot) and ``summary.json``."""
    tables = synthesis_tables(syn)
    best = syn.best
    if best is None or best.data is None:
        raise ValueError("a synthesis without a compliant candidate has no design to write")
    header = (
        f"{SYNTHESIZED_MARK} from {syn.input_data['name']!r}: {best.candidate.label};"
        f" cost {best.cost:.4g} (input {syn.input_cost:.4g}; the [cost] section's assumptions)\n"
    )
    summary = {
        "design": best.data["name"],
        "candidate": best.candidate.label,
        "cost": best.cost,
        "input_cost": syn.input_cost,
        "margin": syn.margin,
        "candidates": syn.total,
        "screened": syn.screened,
        "tuned": len(syn.results),
        "changes": [dataclasses.asdict(c) for c in syn.changes],
        "lines": [dataclasses.asdict(ln) | {"passed": ln.passed} for ln in best.lines],
    }
    if syn.structure != "cascade":  # the default's summary as it always was
        summary |= {"structure": syn.structure, "youla_axes": list(best.youla_axes)}
    texts = {
        "design.toml": header + to_toml(best.data),
        "summary.json": json_text(summary),
        "synthesis.md": "\n".join(t.to_markdown() for t in tables) + "\n![Pareto front](synthesis_front.png)\n",
    }
    front = plots.synthesis_front(tables[-1], best.cost, best.lines[1].required)
    return _write_study(out, tables, {"synthesis_front": front}, texts)


def write_limit(study: Sequence[AxisLimit], out: str | Path) -> Path:
    """The limit table (CSV, Markdown with the verdicts) and Fig. 6 with the limit (PNG, SVG)
    into folder ``out`` (checked and written atomically, :func:`.outputs.output_folder`).

    Parameters
    ----------
    study : Sequence[AxisLimit]
        One limit per axis.
    out : str | Path
        Output folder.

    Returns
    -------
    Path
        The folder.
    """
    table = limit_table(study)
    goal = study[0].goal_ppm if study else 1.0
    with output_folder(out) as tmp:
        write_table(tmp, table)
        write_figure(tmp, LIMIT_FIGURE, plots.fig6_limit(table, goal))
        atomic_write(tmp / "limit_study.md", table.to_markdown() + f"\n![Fig. 6 with the limit]({LIMIT_FIGURE}.png)\n")
    return Path(out)
