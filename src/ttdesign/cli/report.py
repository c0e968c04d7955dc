"""``ttdesign report``: the main job, one HTML report (and Markdown) of a design."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ttdesign.analysis.table10 import ComplianceLine
from ttdesign.cli.common import MAX_WORKERS, UsageError, count, design_of, seed
from ttdesign.cli.scheduler import scheduler_arg
from ttdesign.design import Design
from ttdesign.report.outputs import check_cache_folder, check_output_folder
from ttdesign.report.pipeline import write_report

__all__ = ["cmd_report"]


def cmd_report(args: argparse.Namespace) -> int:
    design = design_of(args)
    workers = count("--workers", args.workers, 1, MAX_WORKERS)
    samples = count("--samples", args.samples, 1, 10_000_000)
    montecarlo_seed = seed(args.seed)
    synthesis = _synthesis(args.synthesis, design)
    out = check_output_folder(args.out, "--out")
    scheduler = scheduler_arg(args.scheduler)
    cache = None
    if not args.no_cache:
        cache = check_cache_folder(args.cache or out.parent / ".ttdesign-cache", "--cache")
        if cache == out or out in cache.parents or cache in out.parents:
            raise UsageError(f"--cache {cache}: inside --out {out} or around it; give a cache folder beside it")
    folder, summary = write_report(
        design,
        out,
        cache_dir=cache,
        scheduler=scheduler,
        workers=workers,
        tune=args.tune,
        progress=not args.quiet,
        montecarlo_samples=samples,
        montecarlo_seed=montecarlo_seed,
        scene3d=args.scene3d,
        pdf=args.pdf,
        synthesis=synthesis,
    )
    # A PDF or 3D page that could not be made is one line; the report itself is complete, so
    # the exit status stays the report's (docs/report.md).
    if summary["pdf_note"]:
        print(f"ttdesign: warning: --pdf: {summary['pdf_note']}; report.pdf not written", file=sys.stderr)
    if summary["scene_note"]:
        print(f"ttdesign: warning: {summary['scene_note']}", file=sys.stderr)
    failed = [
        ln["line"] for ln in summary["compliance"] if ln["predicted"] is not None and not ComplianceLine(**ln).passed
    ]
    extras = "".join(f", {name}" for name in (summary["files"]["scene"], summary["files"]["pdf"]) if name)
    print(
        f"wrote {folder}/report.html{extras} ({summary['seconds']:.1f} s;"
        f" computed: {', '.join(summary['computed']) or 'none'}; from cache: {', '.join(summary['cached']) or 'none'})"
    )
    print(
        f"Table 10: {len(summary['compliance']) - len(failed)} of {len(summary['compliance'])} lines pass"
        + (f"; fails: {', '.join(failed)}" if failed else "")
    )
    return 0


#: What ``--synthesis`` accepts, for its error line.
_SYNTHESIS_ALLOWED = "the summary.json that ttdesign synthesize wrote for this design, or its folder"


def _synthesis(text: str | None, design: Design) -> dict | None:
    """The parsed ``summary.json`` of ``ttdesign synthesize`` named by ``--synthesis`` (a file
    or the synthesis folder), checked to be a synthesis of ``design``; a UsageError if not."""
    if text is None:
        return None
    path = Path(text)
    if path.is_dir():
        path = path / "summary.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(
            f"--synthesis: got {text} ({getattr(exc, 'strerror', None) or exc}); allowed: {_SYNTHESIS_ALLOWED}"
        ) from None
    except json.JSONDecodeError:
        raise UsageError(f"--synthesis: got {text} (not JSON); allowed: {_SYNTHESIS_ALLOWED}") from None
    needed = ("design", "candidate", "cost", "input_cost", "changes", "lines")
    if not isinstance(data, dict) or any(k not in data for k in needed):
        raise UsageError(f"--synthesis: got {text} (not a synthesis summary); allowed: {_SYNTHESIS_ALLOWED}")
    if data["design"] != design.name:
        raise UsageError(
            f"--synthesis: got a synthesis of {data['design']!r}; allowed: one of this design, {design.name!r}"
        )
    return data
