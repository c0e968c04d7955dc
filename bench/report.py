"""Benchmark: the whole default design report, cold and from the cache, in the same run.

    python bench/report.py

1. Baseline: the report with every section computed in this one process (``workers=1``).
2. The report as `ttdesign report` runs it: sections on the local process pool (one worker
   per CPU), no cache.
3. A rerun that changes nothing: every section from the cache (only figures and files).
Prints the seconds of each and the ratios against the baseline. The issue's target: the
default report under 2 minutes on a 2-core machine (run 2).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from ttdesign.analysis.parallel import available_cpus
from ttdesign.design import load_design
from ttdesign.report.writer import write_report


def main() -> None:
    design = load_design()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        write_report(design, root / "serial", cache_dir=None, workers=1, progress=False)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        write_report(design, root / "pool", cache_dir=root / "cache", progress=False)
        pool = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, summary = write_report(design, root / "cached", cache_dir=root / "cache", progress=False)
        cached = time.perf_counter() - t0
    print(f"CPUs: {available_cpus()}")
    print(f"report, one process (baseline): {serial:7.1f} s")
    print(f"report, process pool:           {pool:7.1f} s   speed ratio {serial / pool:5.2f}")
    print(
        f"report, all from cache:         {cached:7.1f} s   speed ratio {serial / cached:5.2f}"
        f"  ({len(summary['cached'])} sections cached)"
    )
    print(f"under 2 minutes: {'yes' if pool < 120 else 'NO'}")


if __name__ == "__main__":
    main()
