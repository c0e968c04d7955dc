"""Benchmark: the whole default design report, cold and from the cache, in the same run.

    python bench/report.py

1. Baseline: the report with every section computed in this one process (``workers=1``).
2. The report as `ttdesign report` runs it: sections on the local process pool (one worker
   per CPU), no cache.
3. A rerun that changes nothing: every section from the cache (only figures and files).
4. ``ttdesign report --no-cache`` as a whole process (imports and start-up included), cold.
Prints the CPU count, the seconds of each and the ratios against the baseline. The target: the
default report cold in at most 20 s on a 2-core machine (issue 24; it was 40 s), as a whole process (run 4).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ttdesign.analysis.parallel import available_cpus
from ttdesign.design import load_design
from ttdesign.report.pipeline import write_report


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
        t0 = time.perf_counter()
        command = [sys.executable, "-m", "ttdesign.cli", "report", "--no-cache", "--quiet", "--out", str(root / "cli")]
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        whole = time.perf_counter() - t0
    print(f"CPUs: {available_cpus()}")
    print(f"report, one process (baseline): {serial:7.1f} s")
    print(f"report, process pool:           {pool:7.1f} s   speed ratio {serial / pool:5.2f}")
    print(
        f"report, all from cache:         {cached:7.1f} s   speed ratio {serial / cached:5.2f}"
        f"  ({len(summary['cached'])} sections cached)"
    )
    print(f"ttdesign report, whole process: {whole:7.1f} s   speed ratio {serial / whole:5.2f}")
    print(f"cold report within 20 s: {'yes' if whole <= 20 else 'NO'}")


if __name__ == "__main__":
    main()
