"""Typed variants: a kind of component registered once serves every layer. A toy angle
transducer defined in this file alone (its section, its parameters and system, its Table 10
answers, its cost and options) runs ``ttdesign check``, the report's compliance section and a
one-candidate synthesis; and no module outside the registries compares a kind's name."""

from __future__ import annotations

import ast
import dataclasses
import importlib.resources
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ttdesign.analysis import parallel
from ttdesign.analysis.table10 import compliance
from ttdesign.cli import main
from ttdesign.design import BEARINGS, MOTORS, RINGS, SENSORS, Design, DesignError, design_to_dict, load_design, units
from ttdesign.design.schema import integer, quantity
from ttdesign.models.systems.encoder import OpticalEncoder, OpticalEncoderParams
from ttdesign.models.variants import KnobSpec, Option, SensorKind, registered, sensor_kind
from ttdesign.optimization import synthesis as S
from ttdesign.report.sections import run_task

A = units.ARCSEC
TOY = "toy_resolver"


@dataclasses.dataclass(frozen=True)
class ToySection:
    """A perfect resolver: no track error, white noise, a word of ``bits``."""

    noise: float = quantity("noise_arcsec_rms", "arcsec", 0.0, 10.0, doc="Broadband noise, arcsec rms.")
    bits: int = integer("bits", 8, 40, doc="Word length, bits.")
    cost: float = quantity("cost", "1", 0.0, 100.0, doc="Cost of three, cost units.")


class ToyResolver(SensorKind):
    """Every answer a kind gives, from its section alone (an encoder's system with no track)."""

    name = TOY
    label = "toy resolver"
    section_class = ToySection
    accuracy_keys = ()
    noise_keys = ("noise_arcsec_rms",)
    resolution_keys = ("bits",)
    noise_knobs = (KnobSpec("noise_arcsec_rms", "lower", 0.0),)
    source_keys = ("noise_arcsec_rms",)

    def params(self, design: Design, rng: np.random.Generator) -> OpticalEncoderParams:
        s = self.section(design)
        return OpticalEncoderParams(s.bits, 1, (1,), (0.0,), (0.0,), s.noise)

    def budget_params(self, design: Design, psi: tuple[float, float], rng: np.random.Generator) -> Any:
        return dataclasses.replace(self.params(design, rng), noise_rms=design.rate_budget.phi3)

    def system(self, params: OpticalEncoderParams) -> Any:
        return OpticalEncoder(params)

    def peak_error(self, design: Design) -> float:
        return 0.0

    def accuracy_model(self, design: Design) -> str:
        return "toy resolver: no track error"

    def noise(self, design: Design) -> float:
        return self.section(design).noise

    def resolution(self, design: Design) -> float:
        return 2.0 * math.pi / 2 ** self.section(design).bits

    def cost(self, design: Design) -> float:
        return self.section(design).cost

    def options(self, design: Design) -> list[Option]:
        return [Option((("bits", 26),), self.section(design).cost)]

    def option_label(self, settings: Mapping[str, Any]) -> str:
        return f"toy resolver {settings[self.key('bits')]} bits"


TOY_FILE = f"""
[sensor]
type = "{TOY}"

[sensor.{TOY}]
noise_arcsec_rms = 0.001
bits = 26
cost = 0.2
"""


@pytest.fixture
def toy(tmp_path):
    path = tmp_path / "toy.toml"
    path.write_text(TOY_FILE)
    with registered(ToyResolver()):
        yield path


def test_a_registered_kind_is_read_written_and_refused_like_any_section(toy):
    design = load_design(toy)
    assert sensor_kind(design).name == TOY and design.sensor.selected.bits == 26
    assert TOY in SENSORS
    with pytest.raises(DesignError, match=r"sensor\.toy_resolver\.bits: got 4; allowed: an integer >= 8"):
        load_design(toy, [f"sensor.{TOY}.bits=4"])
    with pytest.raises(DesignError, match=r"sensor.type: got 'resolver'; allowed: one of 'inductosyn'"):
        load_design(toy, ["sensor.type=resolver"])


def test_without_its_table_a_kind_cannot_be_chosen(toy):
    with pytest.raises(DesignError, match=r"sensor.type: got 'toy_resolver', whose table \[sensor.toy_resolver\]"):
        load_design(overrides=[f"sensor.type={TOY}"])


def test_the_registration_is_undone():
    with registered(ToyResolver()):
        assert TOY in SENSORS and sensor_kind(TOY).label == "toy resolver"
    assert TOY not in SENSORS
    with pytest.raises(DesignError, match=r"sensor\.type: got 'toy_resolver'; allowed: one of 'inductosyn', 'optical"):
        load_design(overrides=[f"sensor.type={TOY}"])


def test_check_runs_with_the_toy_sensor(toy, capsys):
    code = main(["check", "--no-tune", "--json", "--design", str(toy)])
    assert code in (0, 1)
    lines = {ln["line"]: ln for ln in json.loads(capsys.readouterr().out)["compliance"]}
    # Each encoding line is the toy's own answer, through its section's values.
    assert lines["encoder position accuracy"]["predicted"] == 0.0
    assert lines["encoder broadband noise"]["predicted"] == pytest.approx(0.001, rel=1e-12)
    resolution = 360 * 3600 / 2**26
    assert lines["encoder resolution"]["predicted"] == pytest.approx(resolution, rel=1e-12)


def test_the_report_compliance_reads_the_toy_sections_keys(toy):
    reads, _ = run_task(("compliance", design_to_dict(load_design(toy)), {}))
    assert f"sensor.{TOY}.noise_arcsec_rms" in reads and f"sensor.{TOY}.bits" in reads
    assert not [k for k in reads if k.startswith(("sensor.inductosyn.", "sensor.optical_encoder."))]
    lines = {ln.line: ln for ln in compliance(load_design(toy))}
    assert lines["encoder broadband noise"].sources == (f"sensor.{TOY}.noise_arcsec_rms = 0.001 (design file)",)


def test_a_one_candidate_synthesis_with_the_toy_sensor(toy, monkeypatch):
    # In this process, where the toy is registered (a kind's own module registers it on import,
    # which a worker does when it unpickles the kind's section; this file registers it in a block).
    monkeypatch.setattr(parallel, "available_cpus", lambda: 1)
    design = load_design(toy)
    assert not [c for c in S.candidates(load_design()) if TOY in dict(c.settings).values()]  # not described
    pool = S.candidates(design)
    mine = [c for c in pool if dict(c.settings)[S.SENSOR] == TOY]
    sensor_options = S._options(S.SENSOR, SensorKind, design)
    assert len(mine) == len(pool) // len(sensor_options)  # its one option with every other choice
    data = design_to_dict(design)
    # The one whose other choices are the design's (the paper's magnetic bearing, laminated motor, ...).
    (own,) = [c for c in mine if all(S._get(data, k) == v for k, v in c.settings if not k.startswith("sensor."))]
    assert own.label.startswith("toy resolver 26 bits, magnetic bearing, induction_laminated_copper, roll rings")
    base = S._with(data, [("simulation.disturbances", "components")])
    screened = S.screen(base, own, 0.0)
    assert screened.data is not None, screened.failed  # no track error, quiet, fine: the static lines pass
    result = S.evaluate_candidate(screened, rounds=1)
    # Quieter than the Inductosyn and without its harmonics, the toy reaches every line wherever
    # the Inductosyn does (the default synthesis finds one); the cost is the design's own.
    assert result.feasible, result.reason
    assert all(S.meets(ln, 0.0) for ln in result.lines)
    assert result.cost == pytest.approx(S.design_cost(S._design(result.data)), rel=1e-12)
    assert S._get(result.data, f"sensor.{TOY}.cost") == 0.2


# -- no kind's name compared outside its registry ---------------------------------------------

ROOT = Path(str(importlib.resources.files("ttdesign")))
#: Where the kinds are described: the design's sections and registries, the kinds' modules.
REGISTRIES = (ROOT / "design" / "components.py", ROOT / "models" / "variants")


def _kind_names() -> set[str]:
    return {name for registry in (SENSORS, BEARINGS, MOTORS, RINGS) for name in registry}


def _literals(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return [v for e in node.elts for v in _literals(e)]
    return []


def _compared_kinds(path: Path) -> list[str]:
    names = _kind_names()
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        operands: list[ast.AST] = []
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
        elif isinstance(node, ast.MatchValue):
            operands = [node.value]
        for operand in operands:
            found += [f"line {node.lineno}: {v!r}" for v in _literals(operand) if v in names]
    return sorted(found)


def test_no_module_compares_a_kind_by_its_name():
    modules = [
        p
        for p in sorted(ROOT.rglob("*.py"))
        if "__pycache__" not in p.parts and not any(p == r or r in p.parents for r in REGISTRIES)
    ]
    assert len(modules) > 50
    offenders = {str(p.relative_to(ROOT)): found for p in modules if (found := _compared_kinds(p))}
    assert offenders == {}


def test_the_walker_finds_a_comparison(tmp_path):
    """The check above can fail: a third kind would silently take an ``else`` branch here."""
    bad = tmp_path / "bad.py"
    bad.write_text(
        'def f(d):\n    return 1 if d.sensor.type == "inductosyn" else 2\nx = "air" in ("air", "magnetic")\n'
    )
    assert _compared_kinds(bad) == ["line 2: 'inductosyn'", "line 3: 'air'", "line 3: 'air'", "line 3: 'magnetic'"]
