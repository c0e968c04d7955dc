"""The design report end to end (system level): compliance for every Table 10 line, the
summary first, links and images that resolve, the same strings in Markdown and HTML, renders in
headless Chromium (the whole page, the summary at a laptop's size, the PDF), the cache, a
second design, bad input."""

from __future__ import annotations

import csv
import dataclasses
import html.parser
import json
import re
from pathlib import Path

import numpy as np
import pytest

from ttdesign.analysis.performance import active_points
from ttdesign.analysis.table10 import ComplianceLine, static_lines
from ttdesign.cli import main
from ttdesign.design import builtin_design_path, load_design
from ttdesign.report import browser
from ttdesign.report.formatting import against, number
from ttdesign.report.pipeline import REPORT_ORDER, write_report
from ttdesign.report.sections import TUNING_SECTIONS

CHROMIUM = browser.find_chromium()
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium (Debian's chromium; .ci/run installs it)")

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
        assert row["verdict"] in ("pass", "pass (at limit)", "FAIL")
    assert summary["computed"] and not summary["cached"]
    assert sorted(summary["computed"]) == sorted(
        ["compliance", "pointing", "montecarlo", "rate", "fig5", "budget", "calibration", "tuning", "limit"]
        + [f"tuning_{a}" for a in ("outer", "middle", "inner")]
        + [f"trade_{t}" for t in ("bearings", "transducers", "actuators", "transmission", "structure", "todays_tables")]
        + ["scene"]
    )
    # In the report's order (two runs' summaries differ only in their seconds), not as finished.
    order = (*REPORT_ORDER, *TUNING_SECTIONS)
    assert summary["computed"] == [n for n in order if n in summary["computed"]]


def test_every_image_and_link_resolves(built):
    _, out, _ = built
    parser = _Refs()
    parser.feed((out / "report.html").read_text())
    assert len(parser.refs) > 30
    images = [r for r in parser.refs if r.endswith((".png", ".svg"))]
    assert {"fig3.png", "fig6.png", "fig5.png", "montecarlo.png", "trades.png", "diagram_axis.svg"} <= set(images)
    assert "diagram.svg" in parser.refs  # the whole Diagram, linked
    assert {"summary_pointing.png", "summary_rate_by_axis.png", "summary_fig6.png"} <= set(images)
    assert "table3d.html" in parser.refs and "report.pdf" not in parser.refs  # no PDF asked for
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
    assert again["computed"] == [] and len(again["cached"]) == 19
    changed = load_design(overrides=["pointing.wobble_arcsec=0.01"])
    _, third = write_report(
        changed, base / "third", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES
    )
    # The pointing tolerances (Table 10's budgets, the pointing section's inputs) feed the
    # pointing section, Monte Carlo and the budget; every prediction reads the components' own
    # errors, so nothing else is computed again.
    assert sorted(third["computed"]) == ["budget", "montecarlo", "pointing"]


@needs_chromium
def test_report_renders_in_headless_chromium(built, tmp_path):
    import matplotlib.image

    _, out, _ = built
    width, height = 1280, 9000
    shot = browser.screenshot((out / "report.html").as_uri(), tmp_path / "shot.png", width, height)
    image = matplotlib.image.imread(shot)[..., :3]
    assert image.shape[:2] == (height, width)
    ink = image.mean(axis=2) < 0.9
    assert ink.mean() > 0.03  # not blank
    # The compliance table renders after the summary: its pass (green) and FAIL (red) cells.
    top = image[:2500]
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
    from ttdesign.report import render

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    base, _, _ = built
    monkeypatch.setattr(render, "page_markdown", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        write_report(
            load_design(), tmp_path / "report", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES
        )
    assert list(tmp_path.iterdir()) == []


def test_every_section_evaluates_the_tuned_design_state(built):
    """One design state: the compliance's rate line is the worst of the limit section's loop
    column (the tuned loop with the component models' disturbances, by the batched closed form)
    and its budget the worst of Fig. 6 (the same loop under Table 4's budgets, by the full
    analysis); the tuning section compares the design file's loop with it; design.toml is the
    state (its tuned gains)."""
    _, out, summary = built
    rate = {ln["line"]: ln for ln in summary["compliance"]}["rate stability over 1 deg, all axes"]
    with open(out / "limit.csv", newline="") as handle:
        predicted = max(float(r["tuned_ppm"]) for r in csv.DictReader(handle))
    with open(out / "fig6_sweep.csv", newline="") as handle:
        budgeted = max(float(r["interval_1deg_ppm"]) for r in csv.DictReader(handle))
    with open(out / "tuning_fig6.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert rate["predicted"] == pytest.approx(predicted, rel=1e-9)
    assert rate["budget"] == pytest.approx(budgeted, rel=1e-9)
    assert max(float(r["tuned_two_state_interval_ppm"]) for r in rows) == pytest.approx(budgeted, rel=1e-9)
    assert budgeted < max(float(r["baseline_interval_ppm"]) for r in rows) / 5  # 17.8 ppm before tuning
    assert summary["loop"] == "the tuned loop"
    state = load_design(out / "design.toml")
    assert state.servo.rate_bandwidth != load_design().servo.rate_bandwidth


class _Tables(html.parser.HTMLParser):
    """The header and cell texts of every ``<table id=...>`` of a page."""

    def __init__(self):
        super().__init__()
        self.tables: dict[str, list[list[str]]] = {}
        self._current = None
        self._cell = None

    def handle_starttag(self, tag, attrs):
        if tag == "table" and dict(attrs).get("id"):
            self._current = self.tables.setdefault(dict(attrs)["id"], [])
        elif tag == "tr" and self._current is not None:
            self._current.append([])
        elif tag in ("td", "th") and self._current is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._current[-1].append("".join(self._cell))
            self._cell = None
        elif tag == "table":
            self._current = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _markdown_tables(text: str) -> dict[str, list[list[str]]]:
    """Rows of each Markdown table under its ``### title`` (separator rows dropped)."""
    out, title = {}, None
    for line in text.splitlines():
        if line.startswith("### "):
            title = line[4:]
        elif line.startswith("| ") and title is not None:
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]
            out.setdefault(title, []).append(cells)
    return out


def test_summary_comes_first_with_the_verdict_and_each_failing_line(built):
    _, out, summary = built
    page = (out / "report.html").read_text()
    failing = [ln for ln in summary["compliance"] if not _passes(ln)]
    assert summary["verdict"] == f"{20 - len(failing)} of 20 Table 10 lines pass; {len(failing)} fail."
    # The summary precedes every section; the sections follow in the table of contents' order.
    assert page.index('id="summary"') < page.index('id="contents"') < page.index('<section id="compliance"')
    order = re.findall(r'<li><a href="#([a-z_0-9]+)">', page)
    assert order == re.findall(r'<section id="([a-z_0-9]+)">', page)
    assert order[:4] == ["compliance", "pointing", "montecarlo", "rate"] and order[-1] == "diagram"
    assert [s["line"] for s in summary["shortfalls"]] == [ln["line"] for ln in failing]
    for short in summary["shortfalls"]:
        assert short["line"] in page and short["predicted"] in page and short["required"] in page
    # What binds the rate line: the predicted worst axis, every rate tied at its worst, as the
    # limit table's loop column has them (both through the report's formatter, so as text).
    with open(out / "limit.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    worst_axis = max(rows, key=lambda r: float(r["tuned_ppm"]))["axis"]
    mine = [r for r in rows if r["axis"] == worst_axis]
    tied = [mine[i] for i in active_points([float(r["tuned_ppm"]) for r in mine])]
    rates = " and ".join(number(float(r["rate_dps"])) for r in tied)
    rate = next(s for s in summary["shortfalls"] if s["line"].startswith("rate stability"))
    assert rate["binds"].startswith(f"{worst_axis} axis at {rates} deg/s (the tuned loop"), rate["binds"]
    assert "tuner binds at" in rate["binds"]
    # ... and what the limit of any LTI loop says on that axis, as the limit table has it.
    limits = [float(r["limit_ppm"]) for r in mine]
    verdict = "hardware problem" if max(limits) > 1.0 else "loop problem"
    assert f"a {verdict} by the limit of any LTI loop" in rate["binds"]
    assert "the limit with margins, which decides it, is ttdesign limit's" in rate["binds"]  # not computed here
    assert "fig6_limit.png" in page
    deflection = next(s for s in summary["shortfalls"] if s["line"] == "gimbal deflection")
    assert deflection["binds"].startswith("materials.cfrp.gravity_1inlb_unbalance_arcsec = 0.0013")


def _passes(line: dict) -> bool:
    fields = {f.name for f in dataclasses.fields(ComplianceLine)}
    return ComplianceLine(**{k: v for k, v in line.items() if k in fields}).passed


def test_markdown_and_html_show_the_same_strings(built):
    _, out, _ = built
    parser = _Tables()
    parser.feed((out / "report.html").read_text())
    markdown = (out / "report.md").read_text()
    md_tables = _markdown_tables(markdown)
    titles = dict(
        re.findall(r'<table id="table-([a-z_0-9]+)">\n<caption>(.*?)</caption>', (out / "report.html").read_text())
    )
    assert len(titles) > 15
    for table_id, title in titles.items():
        assert parser.tables[f"table-{table_id}"] == md_tables[html.unescape(title)], table_id
    # The per-table Markdown files say the same as the report.
    assert (out / "compliance.md").read_text().split("\n", 2)[2] in markdown


def test_numbers_read_as_an_engineer_writes_them(built):
    """No machine notation in the page (the CSV keeps full precision): margins rounded at the
    requirement's precision (the test-package cube's float round-off of 12 in shows as 0)."""
    _, out, _ = built
    text = re.sub(r"<[^>]+>", " ", (out / "report.html").read_text().split("</style>")[1])
    assert not re.findall(r"\d[eE][+-]?\d", text)
    parser = _Tables()
    parser.feed((out / "report.html").read_text())
    rows = {r[0]: r for r in parser.tables["table-compliance"][1:]}
    header = parser.tables["table-compliance"][0]
    at = {name: header.index(name) for name in ("margin", "predicted")}
    assert rows["test package cube"][at["margin"]] == "0" and rows["gimbal deflection"][at["margin"]] == "-0.0003"
    assert rows["encoder broadband noise"][at["predicted"]] != "0.01"  # a fail never reads as the requirement
    # One notation per column: a margin below 0.0001 in the same ×10ⁿ form as a prediction.
    assert rows["encoder broadband noise"][at["margin"]] == "-4.5×10⁻⁶"
    with open(out / "compliance.csv", newline="") as handle:
        cube = next(r for r in csv.DictReader(handle) if r["requirement"] == "test package cube")
    assert float(cube["margin"]) != 0.0 and abs(float(cube["margin"])) < 1e-12  # full precision kept


def _boxes_page(out: Path, tmp_path: Path) -> Path:
    """A copy of report.html that, once loaded, writes the bounding boxes of the summary's parts."""
    script = """<script>window.addEventListener("load", () => {
      const box = (id) => { const r = document.getElementById(id).getBoundingClientRect();
        return {top: r.top, bottom: r.bottom, height: r.height, width: r.width}; };
      const pre = document.createElement("pre"); pre.id = "boxes";
      pre.textContent = JSON.stringify({width: innerWidth, height: innerHeight, verdict: box("verdict"),
        shortfalls: box("shortfalls"), figures: box("key-figures"), contents: box("contents")});
      document.body.appendChild(pre); });</script>"""
    page = (out / "report.html").read_text()
    page = page.replace("<head>", f'<head><base href="{out.as_uri()}/">', 1).replace("</body>", script + "</body>")
    path = tmp_path / "boxes.html"
    path.write_text(page)
    return path


@needs_chromium
def test_summary_and_verdict_fit_a_laptop_screen(built, tmp_path):
    """At 1366 x 768 the verdict, every failing line and the three key figures are laid out
    above the fold (bounding boxes from Chromium's layout), and the verdict's banner is in the
    screenshot of that first screen."""
    import matplotlib.image

    _, out, _ = built
    dom = browser.dump_dom(_boxes_page(out, tmp_path).as_uri(), 1366, 768)
    boxes = json.loads(html.unescape(re.search(r'<pre id="boxes">(.*?)</pre>', dom, re.DOTALL).group(1)))
    # The layout's width is the screen's; headless Chromium's viewport may be shorter than the
    # window, so the fold is taken at the window's 768 px.
    assert boxes["width"] == 1366
    for part in ("verdict", "shortfalls", "figures"):
        assert boxes[part]["height"] > 0 and 0 <= boxes[part]["top"], part
        assert boxes[part]["bottom"] <= 768, (part, boxes[part])
    assert boxes["figures"]["height"] > 200  # the figures are drawn, not collapsed
    # The failing lines are as wide as the verdict: no column (the fix) hidden behind a scroll.
    assert boxes["shortfalls"]["width"] <= boxes["verdict"]["width"] + 0.5
    shot = browser.screenshot((out / "report.html").as_uri(), tmp_path / "fold.png", 1366, 768)
    image = matplotlib.image.imread(shot)[..., :3]
    assert image.shape[:2] == (768, 1366)
    banner = np.all(np.abs(image - np.array([0xFB, 0xEA, 0xEA]) / 255) < 0.02, axis=2)
    assert banner.sum() > 20_000  # the verdict's background, a 1250 x 30 px strip


@needs_chromium
def test_pdf_first_page_is_the_summary(built, tmp_path, capsys):
    from pypdf import PdfReader

    base, _, summary = built
    out = tmp_path / "pdf"
    args = ["report", "--pdf", "--out", str(out), "--cache", str(base / "cache"), "--samples", str(SAMPLES)]
    assert main([*args, "--quiet"]) == 0
    assert "warning" not in capsys.readouterr().err
    reader = PdfReader(out / "report.pdf")
    first = " ".join(reader.pages[0].extract_text().split())
    assert summary["verdict"] in first and "Table 9" in first and "Table 10 for this design" in first
    assert "electrical lines" in first  # the whole of Table 10 on the datasheet page
    second = " ".join(reader.pages[1].extract_text().split())
    assert "failing line" in second and "failing line" not in first
    assert "1. Table 10 compliance" not in first + second  # the sections start on later pages
    assert len(reader.pages) > 10
    assert [float(v) for v in reader.pages[0].mediabox[2:]] == [612.0, 792.0]  # US Letter
    assert 'href="report.pdf"' in (out / "report.html").read_text()
    listed = json.loads((out / ".ttdesign-output.json").read_text())["files"]["report.pdf"]
    assert listed["size"] == (out / "report.pdf").stat().st_size  # the marker records the PDF it wrote


def test_pdf_without_chromium_is_one_line_and_the_html_is_written(built, tmp_path, capsys, monkeypatch):
    base, _, _ = built
    monkeypatch.setenv("TTDESIGN_CHROMIUM", "no-such-browser-ttdesign")
    out = tmp_path / "nopdf"
    args = ["report", "--pdf", "--out", str(out), "--cache", str(base / "cache"), "--samples", str(SAMPLES)]
    assert main([*args, "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ttdesign: warning: --pdf: no Chromium found")
    assert (out / "report.html").is_file() and not (out / "report.pdf").exists()
    assert 'href="report.pdf"' not in (out / "report.html").read_text()


@needs_chromium
def test_3d_page_renders_offline(built, tmp_path):
    """The report's 3D page loads in Chromium with the network off (every host unresolvable, a
    refusing proxy) and draws the table: the canvas is not blank, and the outer gimbal's blue
    and the test package's yellow are on it."""
    import matplotlib.image

    _, out, _ = built
    page = (out / "table3d.html").read_text()
    assert not re.findall(r"<script[^>]+src=", page) and not re.findall(r"<link[^>]+href=", page)
    shot = browser.screenshot((out / "table3d.html").as_uri(), tmp_path / "scene.png", 900, 700, wait_ms=2000)
    image = matplotlib.image.imread(shot)[..., :3]
    assert image.std() > 0.05
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    assert ((b > r + 0.25) & (b > g + 0.15)).sum() > 2000  # the outer gimbal (0.2, 0.4, 0.78), shaded
    assert ((r > b + 0.4) & (g > b + 0.3)).sum() > 300  # the test package (0.96, 0.78, 0.14)


def _synthesis_summary(tmp_path: Path) -> tuple[Path, list[ComplianceLine]]:
    """A synthesis summary as ``ttdesign synthesize`` writes it, for one change (the drive
    noise lowered) whose lines come from the compliance model of the changed design."""
    changed = load_design(overrides=["sensor.inductosyn.drive_noise_arcsec_rms=0.009"])
    lines = static_lines(changed)
    summary = {
        "design": changed.name,
        "candidate": "drive noise lowered",
        "cost": 7.75,
        "input_cost": 7.5,
        "changes": [{"key": "sensor.inductosyn.drive_noise_arcsec_rms", "before": 0.01, "after": 0.009, "cost": 0.25}],
        "lines": [dataclasses.asdict(ln) | {"passed": ln.passed} for ln in lines],
    }
    folder = tmp_path / "syn"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder, lines


def test_summary_gives_the_synthesis_fix_of_each_failing_line(built, tmp_path, capsys):
    base, _, _ = built
    folder, lines = _synthesis_summary(tmp_path)
    out = tmp_path / "fixed"
    args = ["report", "--out", str(out), "--cache", str(base / "cache"), "--samples", str(SAMPLES), "--quiet"]
    assert main([*args, "--no-3d", "--synthesis", str(folder)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    fixes = {s["line"]: s["fix"] for s in summary["shortfalls"]}
    noise = next(ln for ln in lines if ln.line == "encoder broadband noise")
    assert noise.passed  # the change fixes the line in the model
    assert fixes["encoder broadband noise"] == (
        f"sensor.inductosyn.drive_noise_arcsec_rms 0.01 → 0.009 (cost 0.25); reaches {noise.predicted:.4g} arcsec rms"
    )
    assert fixes["rate stability over 1 deg, all axes"].startswith("sensor.inductosyn.drive_noise_arcsec_rms 0.01")
    deflection = next(ln for ln in lines if ln.line == "gimbal deflection")
    assert fixes["gimbal deflection"].startswith("no key of this line changes")
    assert fixes["gimbal deflection"].endswith("(still fails)") != deflection.passed
    page = (out / "report.html").read_text()
    assert "fix (the rest held)" in page and "drive noise lowered" in page
    # A synthesis of another design is refused before any work, in one line.
    other = json.loads((folder / "summary.json").read_text()) | {"design": "another table"}
    (folder / "summary.json").write_text(json.dumps(other))
    capsys.readouterr()
    assert main([*args[:2], str(tmp_path / "refused"), *args[3:], "--synthesis", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ttdesign: error: --synthesis: got a synthesis of 'another table'")
    assert not (tmp_path / "refused").exists()


def _cells(out: Path) -> dict[str, list[list[str]]]:
    parser = _Tables()
    parser.feed((out / "report.html").read_text())
    return parser.tables


def _one_answer(out: Path, summary: dict) -> None:
    """Every quantity the report states in more than one place says the same in each: each
    Table 10 line's prediction (the compliance section, the datasheet, the Markdown, summary.json),
    the pointing worst case (the compliance and the trades' rows of this design), the
    Inductosyn's peak (the encoder line and the transducer trade), each axis's predicted worst
    1-deg figure and its rates (the summary's note, the limit table's loop column)."""
    tables = _cells(out)
    markdown = _markdown_tables((out / "report.md").read_text())
    json_lines = {ln["line"]: ln for ln in summary["compliance"]}
    for name in ("table-compliance", "table-datasheet"):
        header, *rows = tables[name]
        at = header.index("predicted")
        for row in rows:
            line = json_lines[row[0]]
            assert row[at] == against(line["predicted"], f"{line['sense']} {line['required']:g}"), (name, row[0])
    md = {r[0]: r for r in markdown["Table 10 for this design: requirement, budget, prediction, margin"][1:]}
    html_sheet = {r[0]: r for r in tables["table-datasheet"][1:]}
    assert md == html_sheet
    pointing = against(json_lines["pointing accuracy"]["predicted"], "<= 0.1")
    rows = {
        f"{name}:{r[0]}": r
        for name in ("table-trade_bearings", "table-trade_transducers", "table-trade_todays_tables")
        for r in tables[name][1:]
    }
    at = tables["table-trade_bearings"][0].index("pointing worst (arcsec)")
    assert rows["table-trade_bearings:magnetic"][at] == pointing
    at = tables["table-trade_transducers"][0].index("pointing worst (arcsec)")
    assert rows["table-trade_transducers:Inductosyn, calibrated (Eq. 10 fit)"][at] == pointing
    peak_at = tables["table-trade_transducers"][0].index("peak error (arcsec)")
    peak = against(json_lines["encoder position accuracy"]["predicted"], "<= 0.02")
    assert rows["table-trade_transducers:Inductosyn, calibrated (Eq. 10 fit)"][peak_at] == peak
    at = tables["table-trade_todays_tables"][0].index("pointing worst (arcsec)")
    assert rows["table-trade_todays_tables:recommended (this design)"][at] == pointing
    # Each axis's worst predicted figure: the summary's note against the limit table's loop column.
    with open(out / "limit.csv", newline="") as handle:
        limit = list(csv.DictReader(handle))
    page = (out / "report.html").read_text()
    for axis in ("outer", "middle", "inner"):
        mine = [r for r in limit if r["axis"] == axis]
        values = [float(r["tuned_ppm"]) for r in mine]
        where = " and ".join(f"{number(float(mine[i]['rate_dps']))} deg/s" for i in active_points(values))
        stated = f"{axis} {number(max(values))} ppm at {where.split(' and ')[0]}"
        assert stated in page and stated in (out / "report.md").read_text(), stated
    rate = json_lines["rate stability over 1 deg, all axes"]
    assert number(rate["predicted"]) == number(max(float(r["tuned_ppm"]) for r in limit))


def test_one_answer_everywhere(built):
    _, out, summary = built
    _one_answer(out, summary)


@pytest.fixture(scope="module")
def what_if(built):
    """The same report after a what-if: the package counterbalanced to 0.7 in-lb."""
    base, _, _ = built
    changed = load_design(overrides=["structure.test_package_unbalance_inlb=0.7"])
    out, summary = write_report(
        changed, base / "what_if", cache_dir=base / "cache", progress=False, montecarlo_samples=SAMPLES, scene3d=False
    )
    return out, summary


def test_a_what_if_changes_every_statement_of_what_it_changed(built, what_if):
    """Every quantity agrees with itself after the change, and each sentence that states the
    changed value states the new one (the structure trade's unbalance, the deflection's inputs)."""
    before = built[2]
    out, summary = what_if
    _one_answer(out, summary)
    page = html.unescape((out / "report.html").read_text())
    assert "under the design's 0.7 in-lb unbalance" in page and "1 in-lb unbalance aluminum" not in page
    lines = {ln["line"]: ln for ln in summary["compliance"]}
    old = {ln["line"]: ln for ln in before["compliance"]}
    assert lines["gimbal deflection"]["predicted"] == pytest.approx(0.7 * old["gimbal deflection"]["predicted"])
    assert "structure.test_package_unbalance_inlb = 0.7 (design file)" in lines["gimbal deflection"]["sources"]


def test_every_failing_line_has_a_fix_that_makes_it_pass(built, capsys):
    """summary.json: a fix with a target value for each failing line; each, applied with --set
    to the report's design state (design.toml, the tuned loop held: --no-tune), makes its line
    pass (``ttdesign check``)."""
    _, out, summary = built
    failing = [ln["line"] for ln in summary["compliance"] if not _passes(ln)]
    assert failing and sorted(summary["fixes"]) == sorted(failing)
    for line in failing:
        fix = summary["fixes"][line]["fix"]
        assert fix is not None and isinstance(fix["value"], float) and fix["set"].startswith(fix["key"] + "=")
        code = main(["check", "--design", str(out / "design.toml"), "--no-tune", "--json", "--set", fix["set"]])
        after = {ln["line"]: ln for ln in json.loads(capsys.readouterr().out)["compliance"]}
        assert _passes(after[line]), (line, fix["set"], after[line]["predicted"])
        assert code in (0, 1)
        for other in fix["breaks"]:
            assert not _passes(after[other])


def test_the_page_has_unique_ids(built):
    _, out, _ = built
    ids = re.findall(r'\bid="([^"]+)"', (out / "report.html").read_text())
    assert len(ids) == len(set(ids)), sorted({i for i in ids if ids.count(i) > 1})
