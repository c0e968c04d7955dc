"""The simulated Fig. 6 sweep's folder: its marker, checkpoints, table and figure.

``ttdesign sweep --method simulate --out DIR`` keeps everything in ``DIR``:

- ``.ttdesign-sweep``: the marker, written with the first checkpoint (a sweep interrupted
  before any has written nothing), naming the design and options the sweep was started with
  (a JSON object). Only a folder holding it is reused, and only by ``--resume``
  with the same design and options; a non-empty folder without it is refused.
- ``checkpoints/p<point>-r<run>-s<segment>.npz``: the last completed segment of each run (the
  older checkpoint of the run, which this command wrote, is removed once the newer is in place).
- at the end: ``simulated_sweep.csv`` and ``.md`` (the table) and ``simulated_sweep.png`` and
  ``.svg`` (the figure).

Every file is written to a temporary name and renamed into place (:func:`atomic_write`), so an
interrupt or a crash leaves the last complete checkpoint of each run, from which ``--resume``
continues.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import ticker
from matplotlib.figure import Figure

from ttdesign import __version__
from ttdesign.analysis.simulated_sweep import CHECKPOINT_LAYOUT, Checkpoint, PointResult, SweepSpec, run_sweep
from ttdesign.design import Design, design_to_dict, units
from ttdesign.models.fast_diagram import STATE_LAYOUT
from ttdesign.report.pipeline import atomic_write, write_figure, write_table
from ttdesign.report.tables import Table

__all__ = ["MARKER", "SweepFolder", "SweepFolderError", "sweep_figure", "sweep_table", "write_simulated_sweep"]

MARKER = ".ttdesign-sweep"
#: Below this variance ratio the control variate saved less than half the plain estimator's time.
STRONG_RATIO = 2.0
_CHECKPOINT = re.compile(r"^p(\d{4})-r(\d{3})-s(\d{5})\.npz$")


class SweepFolderError(ValueError):
    """The output folder cannot be used (one line, naming the option)."""


def sweep_key(design: Design, spec: SweepSpec) -> str:
    """A digest of the design, the options, the simulation Diagram's state layout and the
    checkpoints' layout (what the checkpoints hold): what a resumed sweep must share."""
    payload = {"design": design_to_dict(design), "spec": spec.key(), "state": STATE_LAYOUT}
    payload["checkpoint"] = CHECKPOINT_LAYOUT
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()


class SweepFolder:
    """The checkpoint store of one sweep in ``path`` (see the module docstring)."""

    def __init__(self, path: str | Path, design: Design, spec: SweepSpec, resume: bool):
        self.path = Path(path)
        key = sweep_key(design, spec)
        marker = self.path / MARKER
        if self.path.exists() and not self.path.is_dir():
            raise SweepFolderError(f"--out {self.path}: exists and is not a folder")
        if self.path.exists() and any(self.path.iterdir()):
            try:
                held = json.loads(marker.read_text())
            except (OSError, ValueError):
                raise SweepFolderError(
                    f"--out {self.path}: not empty and not a folder of `ttdesign sweep --method simulate`"
                    f" (no valid {MARKER}); choose a new or empty folder"
                ) from None
            if not resume:
                raise SweepFolderError(
                    f"--out {self.path}: holds a simulated sweep already; add --resume to continue it,"
                    " or choose a new folder"
                )
            if held.get("key") != key:
                raise SweepFolderError(
                    f"--resume: {self.path} holds a sweep of another design or other options ({held.get('options')}),"
                    " or of an older simulation Diagram; rerun with those, or choose a new folder"
                )
        self._marker: dict[str, Any] | None = None
        if not (self.path.exists() and any(self.path.iterdir())):
            # Written with the first checkpoint: a sweep stopped before it has written nothing.
            record: dict[str, Any] = {"command": "ttdesign sweep --method simulate", "version": __version__, "key": key}
            record["options"] = spec.key()
            self._marker = record
        self.checkpoints = self.path / "checkpoints"
        self._latest = self._scan()

    def _scan(self) -> dict[tuple[int, int], int]:
        latest: dict[tuple[int, int], int] = {}
        if self.checkpoints.is_dir():
            for entry in self.checkpoints.iterdir():
                match = _CHECKPOINT.match(entry.name)
                if match:
                    point, run, segment = (int(g) for g in match.groups())
                    latest[point, run] = max(latest.get((point, run), -1), segment)
        return latest

    def _file(self, point: int, run: int, segment: int) -> Path:
        return self.checkpoints / f"p{point:04d}-r{run:03d}-s{segment:05d}.npz"

    def latest(self, point: int, run: int) -> tuple[int, Checkpoint] | None:
        segment = self._latest.get((point, run))
        if segment is None:
            return None
        with np.load(self._file(point, run, segment)) as data:
            return segment, Checkpoint.from_arrays(data)

    def save(self, point: int, run: int, segment: int, checkpoint: Checkpoint) -> None:
        if self._marker is not None:  # the first checkpoint: the folder and its marker first
            self.path.mkdir(parents=True, exist_ok=True)
            atomic_write(self.path / MARKER, json.dumps(self._marker, indent=2) + "\n")
            self._marker = None
        buffer = io.BytesIO()
        np.savez(buffer, **checkpoint.to_arrays())  # type: ignore[arg-type]  # numpy's stub: keywords typed as allow_pickle
        atomic_write(self._file(point, run, segment), buffer.getvalue())
        previous = self._latest.get((point, run))
        self._latest[point, run] = segment
        if previous is not None and previous != segment:
            self._file(point, run, previous).unlink(missing_ok=True)  # this command's own older checkpoint


def sweep_table(results: Sequence[PointResult], spec: SweepSpec) -> Table:
    """Per point: the closed form, the linear loop's exact value of the simulated statistic,
    the simulated value and its 95% half-width, agreement, the dominant nonlinear cause of a
    disagreement with each cause's share (ppm), and the variance ratio of the control
    variate."""
    rows = []
    for r in results:
        causes = r.causes_ppm
        rows.append(
            [
                r.plan.axis_name,
                r.plan.requested / units.DEG,
                r.plan.closed_form_ppm,
                r.linear_ppm,
                r.simulated_ppm,
                r.ci95_ppm,
                "yes" if r.agrees else "no",
                r.cause,
                causes["hysteresis"],
                causes["stick-slip"],
                causes["quantization"],
                r.runs,
                r.simulated_seconds,
                r.variance_ratio,
            ]
        )
    columns = [
        "axis", "rate_dps", "closed_form_ppm", "linear_ppm", "simulated_ppm", "ci95_ppm", "agrees", "nonlinear_cause",
        "hysteresis_ppm", "stick_slip_ppm", "quantization_ppm", "runs", "simulated_s", "variance_ratio",
    ]  # fmt: skip

    def name(r: PointResult) -> str:
        return f"{r.plan.axis_name} {r.plan.requested / units.DEG:.4g} deg/s"

    disagree = [f"{name(r)} ({r.cause})" for r in results if not r.agrees]
    unstable = [name(r) for r in results if r.plan.surrogate is None]
    strong = [name(r) for r in results if r.plan.surrogate is not None and r.variance_ratio < STRONG_RATIO]
    runs = f"{spec.runs} runs" if spec.runs > 1 else "one run"
    notes = [
        f"rate stability over the 1-deg interval; simulated: the linear loop's exact value (linear_ppm) plus the"
        f" mean difference of the nonlinear Diagram's statistic and the linear loop's on the same noise, over"
        f" {runs} per point (seed {spec.seed}), with its 95% interval (Student t over batch means);"
        f" relative precision asked {spec.precision:g}",
        "variance_ratio: the plain estimator's variance over the control variate's, how many times the simulated"
        " statistics the plain estimator would have needed for the same interval",
        f"disagreeing (the linear value outside the interval and more than {spec.precision:g} from the simulated"
        " one, relative): " + (", ".join(disagree) if disagree else "none"),
        f"nonlinearity strong (variance ratio below {STRONG_RATIO:g}: as long as the plain estimator): "
        + (", ".join(strong) if strong else "none"),
    ]
    if unstable:
        notes.append(
            "no closed form (the linearized loop is unstable there; plain estimator, variance ratio 1): "
            + ", ".join(unstable)
        )
    return Table("simulated_sweep", "Fig. 6 by simulation against the closed form", columns, rows, notes)


def sweep_figure(results: Sequence[PointResult], goal_ppm: float = 1.0) -> Figure:
    """Simulated values with their 95% intervals beside the closed form, one panel per axis;
    points that disagree are drawn in red."""

    axes = sorted({r.plan.axis for r in results})
    fig, panels = plt.subplots(1, len(axes), figsize=(4.2 * len(axes), 3.8), dpi=100, squeeze=False)
    for panel, axis in zip(panels[0], axes, strict=True):
        data = sorted((r for r in results if r.plan.axis == axis), key=lambda r: abs(r.plan.requested))
        rate = np.array([abs(r.plan.requested) / units.DEG for r in data])
        panel.loglog(rate, [r.plan.closed_form_ppm for r in data], "-", color="0.3", label="closed form")
        for agrees, color in ((True, "C0"), (False, "C3")):
            sel = [r for r in data if r.agrees == agrees]
            if sel:
                x = [abs(r.plan.requested) / units.DEG for r in sel]
                y = np.array([r.simulated_ppm for r in sel])
                err = np.minimum([r.ci95_ppm for r in sel], 0.999 * y)  # a log axis cannot go below zero
                label = "simulated, 95%" if agrees else "simulated, disagrees"
                panel.errorbar(x, y, yerr=[err, [r.ci95_ppm for r in sel]], fmt="o", ms=4, color=color, label=label)
        panel.axhline(goal_ppm, color="r", lw=0.8, ls=":")
        panel.yaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
        panel.yaxis.set_minor_formatter(ticker.FormatStrFormatter("%g"))
        panel.set_title(f"{data[0].plan.axis_name} axis")
        panel.set_xlabel("rate, deg/s")
        panel.grid(True, which="both", alpha=0.3)
    panels[0][0].set_ylabel("rate stability over 1 deg, ppm")
    panels[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_simulated_sweep(
    design: Design,
    spec: SweepSpec,
    out: str | Path,
    resume: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Path, list[PointResult]]:
    """Run (or resume) the simulated sweep with its checkpoints in ``out``; write its table and
    figure there. Raises :class:`SweepFolderError` for a folder it must not use."""
    folder = SweepFolder(out, design, spec, resume)
    results = run_sweep(design, spec, folder, scheduler, workers, progress)
    write_table(folder.path, sweep_table(results, spec))
    write_figure(folder.path, "simulated_sweep", sweep_figure(results))
    return folder.path, results
