"""Writing results: tables (CSV, Markdown), figures (PNG, SVG), JSON; always atomically.

Files are first written to a temporary sibling and renamed into place, and a whole output
folder is assembled in a temporary folder and renamed, so an interrupted or failed run never
leaves a half-written file or report behind.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from ttdesign.design import Design, design_to_dict, to_toml
from ttdesign.tables import Table

__all__ = [
    "atomic_write",
    "output_folder",
    "write_figure",
    "write_json",
    "write_pointing_study",
    "write_table",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data.encode() if isinstance(data, str) else data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


@contextlib.contextmanager
def output_folder(path: str | Path) -> Iterator[Path]:
    """Yield a temporary folder; on success it replaces ``path`` whole, on failure it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp.", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if path.exists():
        old = path.with_name(f".{path.name}.old.{os.getpid()}")
        os.replace(path, old)
    os.replace(tmp, path)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_table(folder: Path, table: Table) -> list[Path]:
    """``<name>.csv`` and ``<name>.md`` of ``table`` in ``folder``."""
    return [
        atomic_write(folder / f"{table.name}.csv", table.to_csv()),
        atomic_write(folder / f"{table.name}.md", table.to_markdown()),
    ]


def write_figure(folder: Path, name: str, fig: Figure, formats: tuple[str, ...] = ("png", "svg")) -> list[Path]:
    """Save ``fig`` as ``<name>.png`` and ``<name>.svg`` in ``folder`` and close it."""
    import matplotlib.pyplot as plt

    paths = []
    for ext in formats:
        buffer = io.BytesIO()
        fig.savefig(buffer, format=ext, metadata={"Date": None} if ext == "svg" else None)
        paths.append(atomic_write(folder / f"{name}.{ext}", buffer.getvalue()))
    plt.close(fig)
    return paths


def write_json(path: Path, data: Any) -> Path:
    return atomic_write(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def write_pointing_study(design: Design, out: str | Path) -> Path:
    """The pointing study (Table 3, Fig. 3, Table 1, Table 10 budget) into folder ``out``."""
    from ttdesign import plots
    from ttdesign.paper import reference
    from ttdesign.pointing_study import pointing_tables

    tables = pointing_tables(design)
    with output_folder(out) as tmp:
        for table in tables.values():
            write_table(tmp, table)
        write_figure(
            tmp,
            "fig3",
            plots.fig3(tables["fig3_series"], tables["fig3_slopes"], reference()["fig3"]["slope_arcsec_per_arcsec"]),
        )
        summary = [f"# Pointing study: {design.name}", ""]
        for name in ("table3", "fig3_slopes", "table1", "table10_pointing"):
            summary.append(tables[name].to_markdown())
        summary.append("![Fig. 3](fig3.png)\n")
        atomic_write(tmp / "pointing_study.md", "\n".join(summary))
        atomic_write(tmp / "design.toml", to_toml(design_to_dict(design)))
    return Path(out)


def write_diagram_svg(diagram, path: str | Path, max_depth: int = 2) -> tuple[Path, str | None]:
    """Write the Diagram as SVG (through Graphviz ``dot``); without Graphviz, the DOT file.

    Returns the path written and, when only DOT could be written, a one-line hint.
    """
    import shutil as _shutil
    import subprocess

    path = Path(path)
    dot_text = diagram.GetGraphvizString(max_depth=max_depth)
    dot = _shutil.which("dot")
    if dot is None:
        dot_path = path.with_suffix(".dot")
        atomic_write(dot_path, dot_text)
        return dot_path, (
            f"Graphviz is not installed: wrote {dot_path}; get the SVG with"
            f" `apt-get install graphviz && dot -Tsvg {dot_path} -o {path}`"
        )
    result = subprocess.run([dot, "-Tsvg"], input=dot_text.encode(), capture_output=True, check=True)
    atomic_write(path, result.stdout)
    return path, None


def write_simulation(result, out: str | Path) -> Path:
    """The logged signals of a simulation as NPZ and CSV, and a plot, into folder ``out``."""
    import numpy as np

    from ttdesign import plots

    with output_folder(out) as tmp:
        buffer = io.BytesIO()
        np.savez_compressed(buffer, time=result.time, **result.signals)
        atomic_write(tmp / "signals.npz", buffer.getvalue())
        atomic_write(tmp / "signals.csv", plots.simulation_csv(result))
        write_figure(tmp, "simulation", plots.simulation(result))
        write_json(
            tmp / "run.json",
            {"seed": result.seed, "rates_rad_per_s": list(result.rates), "samples": int(result.time.size)},
        )
    return Path(out)


def write_sweep(design: Design, out: str | Path) -> Path:
    """Fig. 6 (the closed-form sweep), its verdict, the aliasing and Table 2 tables into ``out``."""
    from ttdesign import plots
    from ttdesign.rate_stability import RateAnalyzer
    from ttdesign.rate_study import aliasing_table, sweep_results, sweep_table, sweep_verdict, table2_check

    analyzer = RateAnalyzer(design)
    results = sweep_results(design, analyzer)
    table = sweep_table(results)
    table.notes = sweep_verdict(results)
    tables = [table, aliasing_table(design), table2_check(results, design)]
    with output_folder(out) as tmp:
        for t in tables:
            write_table(tmp, t)
        write_figure(tmp, "fig6", plots.fig6(table))
        atomic_write(tmp / "sweep.md", "\n".join(t.to_markdown() for t in tables) + "\n![Fig. 6](fig6.png)\n")
    return Path(out)


def write_fig5(design: Design, out: str | Path, duration: float = 20.0, seed: int | None = None) -> Path:
    """Fig. 5 (simulated and closed-form autocorrelation at 1 rad/s) and the Allan deviation."""
    from ttdesign import plots
    from ttdesign.rate_stability import RateAnalyzer
    from ttdesign.rate_study import allan_table, fig5_table

    analyzer = RateAnalyzer(design)
    table, summary = fig5_table(design, duration=duration, seed=seed, analyzer=analyzer)
    adev = allan_table(analyzer.analyze(2, 1.0))
    with output_folder(out) as tmp:
        for t in (table, summary, adev):
            write_table(tmp, t)
        write_figure(tmp, "fig5", plots.fig5(table))
        write_figure(tmp, "allan", plots.allan(adev))
        atomic_write(tmp / "fig5.md", summary.to_markdown() + adev.to_markdown() + "\n![Fig. 5](fig5.png)\n")
    return Path(out)


def write_calibration(design: Design, out: str | Path, seed: int = 0) -> Path:
    """The Inductosyn and optical-encoder calibration tables and the residual plot."""
    from ttdesign import plots
    from ttdesign.calibration import encoder_table, inductosyn_table

    tables = [inductosyn_table(design, seed=seed), encoder_table(design)]
    with output_folder(out) as tmp:
        for t in tables:
            write_table(tmp, t)
        write_figure(tmp, "calibration", plots.calibration(tables[0], tables[1]))
        atomic_write(tmp / "calibration.md", "\n".join(t.to_markdown() for t in tables) + "\n![](calibration.png)\n")
    return Path(out)


def write_budget(design: Design, out: str | Path) -> Path:
    """Pointing allocations (equal difficulty, cost) and the rate allocation, as tables."""
    from ttdesign.budget_study import budget_tables

    tables = budget_tables(design)
    with output_folder(out) as tmp:
        for t in tables:
            write_table(tmp, t)
        atomic_write(tmp / "budget.md", "\n".join(t.to_markdown() for t in tables))
    return Path(out)


def write_tuning(design: Design, out: str | Path, max_iterations: int | None = None, progress=None) -> Path:
    """The tuning study into ``out``: the tuned loops for both estimators, Fig. 6 of the
    baseline and the tuned loops with the dominant source at each rate, and the tuned designs."""
    from ttdesign import plots
    from ttdesign.design import design_to_dict, to_toml
    from ttdesign.tuning_study import comparison_table, tune_both_estimators, tuning_table, verdict

    tuned = tune_both_estimators(design, max_iterations, progress)
    summary = tuning_table([r for results, _ in tuned.values() for r in results])
    designs = {"baseline": design} | {f"tuned_{kind}": d for kind, (_, d) in tuned.items()}
    comparison = comparison_table(designs)
    comparison.notes = verdict(comparison)
    with output_folder(out) as tmp:
        for t in (summary, comparison):
            write_table(tmp, t)
        write_figure(tmp, "tuning_fig6", plots.tuning_fig6(comparison))
        for kind, (_, d) in tuned.items():
            atomic_write(tmp / f"tuned_{kind}.toml", to_toml(design_to_dict(d)))
        atomic_write(
            tmp / "tuning.md",
            summary.to_markdown() + "\n" + comparison.to_markdown() + "\n![Fig. 6, tuned](tuning_fig6.png)\n",
        )
    return Path(out)
