"""The design report end to end (system level): compliance for every Table 10 line, links and
images that resolve, a render in headless Chromium, the cache, a second design, bad input."""

from __future__ import annotations

import csv
import html.parser
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ttdesign.cli import main
from ttdesign.design import builtin_design_path, load_design
from ttdesign.report.writer import write_report

ROOT = Path(__file__).resolve().parents[1]
AIR = builtin_design_path("air_bearing_table")
SAMPLES = 40_000


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    out, summary = write_report(
        load_design(), base / "report", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES
    )
    return base, out, summary


class _Refs(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.add(attrs["id"])
        if tag == "img":
            self.refs.append(attrs["src"])
        if tag == "a":
            self.refs.append(attrs["href"])


def test_compliance_table_has_every_table10_line(built, paper):
    _, out, summary = built
    with open(out / "compliance.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(paper["table10"]) + 1  # the rate range has two ends
    for row in rows:
        assert np.isfinite(float(row["predicted"])), row
        assert row["verdict"] in ("pass", "FAIL")
    assert summary["computed"] and not summary["cached"]
    assert sorted(summary["computed"]) == sorted(
        ["compliance", "pointing", "montecarlo", "rate", "fig5", "budget", "calibration", "tuning"]
        + [f"tuning_{a}" for a in ("outer", "middle", "inner")]
        + [f"trade_{t}" for t in ("bearings", "transducers", "actuators", "transmission", "structure", "todays_tables")]
    )


def test_every_image_and_link_resolves(built):
    _, out, _ = built
    parser = _Refs()
    parser.feed((out / "report.html").read_text())
    assert len(parser.refs) > 30
    images = [r for r in parser.refs if r.endswith((".png", ".svg"))]
    assert {"fig3.png", "fig6.png", "fig5.png", "montecarlo.png", "trades.png", "diagram.svg"} <= set(images)
    for ref in parser.refs:
        if ref.startswith("#"):
            assert ref[1:] in parser.ids, ref
        else:
            assert (out / ref).is_file() and (out / ref).stat().st_size > 0, ref
    for name in ("report.md", "design.toml", "summary.json", "trade_bearings.csv", "trade_todays_tables.csv"):
        assert (out / name).is_file()
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".report.")]  # no temporary folders left


def test_rerun_reuses_the_cache_and_recomputes_only_what_changed(built):
    base, _, _ = built
    _, again = write_report(
        load_design(), base / "again", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES
    )
    assert again["computed"] == [] and len(again["cached"]) == 17
    changed = load_design(overrides=["pointing.wobble_arcsec=0.01"])
    _, third = write_report(
        changed, base / "third", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES
    )
    # The pointing tolerances feed pointing, Monte Carlo, budget, compliance and the trades that
    # compute pointing errors; the rate sweep, Fig. 5, calibration, tuning and the other trades
    # do not.
    assert sorted(third["cached"]) == [
        "calibration",
        "fig5",
        "rate",
        "trade_actuators",
        "trade_structure",
        "trade_transmission",
        "tuning",
        "tuning_inner",
        "tuning_middle",
        "tuning_outer",
    ]


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_report_renders_in_headless_chromium(built, tmp_path):
    import matplotlib.image

    _, out, _ = built
    shot = tmp_path / "shot.png"
    width, height = 1280, 9000
    subprocess.run(
        [
            "chromium",
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--hide-scrollbars",
            f"--window-size={width},{height}",
            f"--screenshot={shot}",
            (out / "report.html").as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    image = matplotlib.image.imread(shot)[..., :3]
    assert image.shape[:2] == (height, width)
    ink = image.mean(axis=2) < 0.9
    assert ink.mean() > 0.03  # not blank
    # The compliance table renders: its pass (green) and FAIL (red) cells near the top.
    top = image[:2000]
    green = np.all(np.abs(top - np.array([216, 240, 216]) / 255) < 0.02, axis=2)
    red = np.all(np.abs(top - np.array([246, 208, 208]) / 255) < 0.02, axis=2)
    assert green.sum() > 2000 and red.sum() > 500
    # The figures render: matplotlib's first colour (31, 119, 180) is drawn only inside them.
    blue = np.all(np.abs(image - np.array([31, 119, 180]) / 255) < 0.03, axis=2)
    assert blue.sum() > 2000


def test_second_design_gives_its_own_report(built):
    base, _, summary = built
    _, air = write_report(
        load_design(AIR), base / "air", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES, tune=False
    )
    ours = {ln["line"]: ln["predicted"] for ln in summary["compliance"]}
    theirs = {ln["line"]: ln["predicted"] for ln in air["compliance"]}
    assert theirs["axis wobble"] == pytest.approx(0.47) and theirs["axes orthogonality"] == pytest.approx(0.4)
    assert theirs["pointing accuracy"] > 10 * ours["pointing accuracy"]
    assert "air-bearing table" in (base / "air" / "report.html").read_text()


def test_malformed_design_gives_one_error_and_no_folder(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[pointing]\nwobbel_arcsec = 0.02\n")
    out = tmp_path / "report"
    assert main(["report", "--design", str(bad), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pointing.wobbel_arcsec" in err[0]
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_failure_while_writing_leaves_no_report(built, tmp_path, monkeypatch):
    from ttdesign.report import writer

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    base, _, _ = built
    monkeypatch.setattr(writer, "_markdown", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        write_report(
            load_design(), tmp_path / "report", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES
        )
    assert list(tmp_path.iterdir()) == []


def test_fig6_shows_baseline_and_tuned_and_compliance_uses_the_tuned_loop(built):
    """The report tunes each axis (tuning itself is tested in test_tuning): the tuned Fig. 6 is
    drawn, and the compliance's rate line, by the fast closed form, equals the worst of the
    tuned Fig. 6 table, computed by the full analysis."""
    _, out, summary = built
    with open(out / "tuning_fig6.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    baseline = max(float(r["baseline_interval_ppm"]) for r in rows)
    tuned = max(float(r["tuned_two_state_interval_ppm"]) for r in rows)
    rate = {ln["line"]: ln for ln in summary["compliance"]}["rate stability over 1 deg, all axes"]
    assert "tuned loop" in rate["model"]
    assert rate["predicted"] == pytest.approx(tuned, rel=1e-5)
    assert tuned < baseline / 5  # 17.8 ppm before
    assert (out / "tuning_fig6.png").is_file() and (out / "tuning.csv").is_file()
