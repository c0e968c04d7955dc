"""The generated design-file reference (docs/_ext/design_reference.py) lists every key of the
schema with its unit, allowed range and default."""

import dataclasses
import importlib
import importlib.resources
import importlib.util
import inspect
import re
import typing
from pathlib import Path

import pytest

from ttdesign.design import Design, design_to_dict, load_design
from ttdesign.design.schema import reference_rows

DOCS = Path(__file__).resolve().parents[1] / "docs"
EXTENSION = DOCS / "_ext" / "design_reference.py"


@pytest.fixture(scope="module")
def extension():
    spec = importlib.util.spec_from_file_location("design_reference", EXTENSION)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _specs(cls, where=""):
    """Every (dotted key, spec) of the schema, walked here independently of reference_rows."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("spec")
        key = spec.key if spec else f.name
        dotted = f"{where}.{key}" if where else key
        registry = f.metadata.get("variants")
        if registry is not None:  # a slot's kinds: each kind's section under its name
            table = f"{where}.{f.metadata['key']}" if f.metadata.get("key") else where
            for name in registry:
                yield from _specs(registry.section(name), f"{table}.{name}")
        elif dataclasses.is_dataclass(hints[f.name]):
            yield from _specs(hints[f.name], dotted)
        else:
            yield dotted, spec


def _flat_keys(table, where=""):
    for key, value in table.items():
        dotted = f"{where}.{key}" if where else key
        if isinstance(value, dict):
            yield from _flat_keys(value, dotted)
        else:
            yield dotted


def test_schema_walk_covers_the_default_design_file():
    assert sorted(k for k, _ in _specs(Design)) == sorted(_flat_keys(design_to_dict(load_design())))


def test_every_key_is_in_the_reference_with_unit_and_range(extension):
    text = extension.reference_markdown()
    lines = {line.split(" | ")[0]: line for line in text.splitlines() if line.startswith("| `")}
    specs = dict(_specs(Design))
    assert len(specs) > 100
    for key, spec in specs.items():
        line = lines.get(f"| `{key}`")
        assert line is not None, f"{key} is missing from the design-file reference"
        if spec.unit:
            assert f"| `{spec.unit}` |" in line, key
        assert f"| {spec.range_text()} |" in line, key
    assert len(lines) == len(specs)


def test_reference_shows_defaults_and_docs(extension):
    text = extension.reference_markdown()
    line = next(x for x in text.splitlines() if x.startswith("| `simulation.servo_period_s`"))
    assert "`0.0009765625`" in line and "1/1024" in line
    line = next(x for x in text.splitlines() if x.startswith("| `pointing.wobble_arcsec`"))
    assert "`[0.02, 0.02, 0.02]`" in line
    assert "### `[bearing.magnetic]`" in text


def test_reference_rows_follow_the_schema():
    rows = reference_rows(Design, design_to_dict(load_design()))
    assert sorted(r.key for r in rows) == sorted(k for k, _ in _specs(Design))
    assert rows[0].key == "name" and rows[1].key == "pointing.encoder_arcsec"
    by_key = {r.key: r for r in rows}
    assert by_key["structure.skin_thickness_in"].unit == "in"
    assert by_key["structure.skin_thickness_in"].default == 0.5
    assert by_key["sensor.type"].allowed == "one of 'inductosyn', 'optical_encoder'"
    assert by_key["tuning.goal_ppm"].section == "tuning"


def test_write_reference_writes_the_rendered_text(extension, tmp_path):
    path = extension.write_reference(tmp_path)
    assert path == tmp_path / "_generated" / "design_reference.md"
    assert path.read_text() == extension.reference_markdown()


def test_every_public_module_is_in_the_api_reference():
    """docs/api.md lists its modules by hand: a new module must be added there."""
    root = Path(str(importlib.resources.files("ttdesign")))
    listed = set(re.findall(r"automodule:: (\S+)", (DOCS / "api.md").read_text()))
    modules = {
        ".".join(("ttdesign", *p.relative_to(root).with_suffix("").parts)).removesuffix(".__init__")
        for p in root.rglob("*.py")
        if "__pycache__" not in p.parts and not p.name.startswith("_")
    }
    assert sorted(modules - listed) == []


#: The modules whose public functions carry numpydoc ``Parameters`` / ``Returns`` sections.
NUMPYDOC_MODULES = (
    "ttdesign.design.components",
    "ttdesign.design.config",
    "ttdesign.design.costs",
    "ttdesign.design.files",
    "ttdesign.design.paper",
    "ttdesign.design.schema",
    "ttdesign.design.units",
    "ttdesign.models.diagram",
    "ttdesign.models.fast_diagram",
    "ttdesign.models.kinematics",
    "ttdesign.models.params",
    "ttdesign.models.plant",
    "ttdesign.models.structure",
    "ttdesign.models.variants.base",
    "ttdesign.models.variants.bearings",
    "ttdesign.models.variants.inductosyn",
    "ttdesign.models.variants.motors",
    "ttdesign.models.variants.optical_encoder",
    "ttdesign.models.variants.rings",
    "ttdesign.models.systems._scalar",
    "ttdesign.models.systems.bearing",
    "ttdesign.models.systems.disturbance",
    "ttdesign.models.systems.encoder",
    "ttdesign.models.systems.estimator",
    "ttdesign.models.systems.fast",
    "ttdesign.models.systems.feedforward",
    "ttdesign.models.systems.inductosyn",
    "ttdesign.models.systems.motor",
    "ttdesign.models.systems.noise",
    "ttdesign.models.systems.servo",
    "ttdesign.models.systems.transmission",
    "ttdesign.models.systems.unbalance",
    "ttdesign.models.systems.youla",
    "ttdesign.analysis.closed_loop",
    "ttdesign.analysis.control_variate",
    "ttdesign.analysis.interval",
    "ttdesign.analysis.limit",
    "ttdesign.analysis.linearize",
    "ttdesign.analysis.margins",
    "ttdesign.analysis.montecarlo",
    "ttdesign.analysis.parallel",
    "ttdesign.analysis.performance",
    "ttdesign.analysis.pointing",
    "ttdesign.analysis.rate_simulation",
    "ttdesign.analysis.rate_stability",
    "ttdesign.analysis.simulate",
    "ttdesign.analysis.simulated_sweep",
    "ttdesign.analysis.stepping",
    "ttdesign.analysis.table10",
    "ttdesign.analysis.torque_demand",
    "ttdesign.analysis.youla",
    "ttdesign.analysis.youla_program",
    "ttdesign.optimization.budget",
    "ttdesign.optimization.calibration",
    "ttdesign.optimization.fixes",
    "ttdesign.optimization.loop_evaluation",
    "ttdesign.optimization.loop_gains",
    "ttdesign.optimization.rate_program",
    "ttdesign.optimization.synthesis",
    "ttdesign.optimization.tuning",
    "ttdesign.report.browser",
    "ttdesign.report.budget_tables",
    "ttdesign.report.calibration_tables",
    "ttdesign.report.compliance",
    "ttdesign.report.console",
    "ttdesign.report.datasheet",
    "ttdesign.report.document",
    "ttdesign.report.formatting",
    "ttdesign.report.graphviz",
    "ttdesign.report.limit_tables",
    "ttdesign.report.outputs",
    "ttdesign.report.pipeline",
    "ttdesign.report.plots",
    "ttdesign.report.pointing_tables",
    "ttdesign.report.rate_tables",
    "ttdesign.report.recording",
    "ttdesign.report.render",
    "ttdesign.report.results",
    "ttdesign.report.scene",
    "ttdesign.report.sections",
    "ttdesign.report.simulated_sweep",
    "ttdesign.report.strict_json",
    "ttdesign.report.summary",
    "ttdesign.report.synthesis_tables",
    "ttdesign.report.tables",
    "ttdesign.report.trades",
    "ttdesign.report.tuning_tables",
    "ttdesign.cli",
    "ttdesign.cli.common",
    "ttdesign.cli.parser",
    "ttdesign.cli.scheduler",
    "ttdesign.cli.check",
    "ttdesign.cli.design",
    "ttdesign.cli.pointing",
    "ttdesign.cli.diagram",
    "ttdesign.cli.simulate",
    "ttdesign.cli.rate",
    "ttdesign.cli.limit",
    "ttdesign.cli.sweep",
    "ttdesign.cli.budget",
    "ttdesign.cli.calibrate",
    "ttdesign.cli.tune",
    "ttdesign.cli.synthesize",
    "ttdesign.cli.report",
)


def _section(doc: str, title: str) -> list[str] | None:
    """The lines of numpydoc section ``title`` of ``doc`` (None if it has none)."""
    lines = inspect.cleandoc(doc).splitlines()
    for i in range(len(lines) - 1):
        if lines[i].strip() == title and set(lines[i + 1].strip()) == {"-"}:
            out = []
            for j in range(i + 2, len(lines)):
                if j + 1 < len(lines) and lines[j + 1].strip() and set(lines[j + 1].strip()) == {"-"}:
                    break  # the next section's title
                out.append(lines[j])
            return out
    return None


def _documented_parameters(doc: str) -> list[str] | None:
    """The names of a numpydoc ``Parameters`` section: its unindented entries (``a, b : float``)."""
    section = _section(doc, "Parameters")
    if section is None:
        return None
    names = []
    for line in section:
        if line.strip() and not line.startswith(" "):
            names += [n.strip().lstrip("*") for n in line.split(" : ")[0].split(",")]
    return names


def _public_functions():
    """The functions of each module's ``__all__`` and the methods its public classes define (not
    inherited ones, not Drake's generated scalar conversions), with whether the first parameter
    (``self``, a classmethod's ``cls``) is implicit."""
    for name in NUMPYDOC_MODULES:
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", ()):
            value = getattr(module, attr)
            if inspect.isfunction(value) and value.__module__ == name:
                yield pytest.param(value, False, id=f"{name}.{attr}")
            elif inspect.isclass(value) and value.__module__ == name:
                for key, raw in vars(value).items():
                    function = getattr(raw, "__func__", raw)
                    own = inspect.isfunction(function) and function.__qualname__ == f"{value.__qualname__}.{key}"
                    if own and not key.startswith("_") and function.__module__ == name:
                        implicit = not isinstance(raw, staticmethod)
                        yield pytest.param(function, implicit, id=f"{name}.{attr}.{key}")


@pytest.mark.parametrize(("function", "implicit_first"), list(_public_functions()))
def test_public_functions_document_every_parameter_and_the_return(function, implicit_first):
    """Python-control's docstrings test: the names of the docstring's Parameters section are the
    signature's, in order, and a function that returns something has a Returns section."""
    doc = inspect.getdoc(function) or ""
    parameters = list(inspect.signature(function).parameters)[1 if implicit_first else 0 :]
    documented = _documented_parameters(doc)
    if parameters:
        assert documented == parameters, f"Parameters section {documented} against the signature {parameters}"
    returns = inspect.signature(function).return_annotation
    if returns not in ("None", None):
        assert _section(doc, "Returns") is not None or _section(doc, "Yields") is not None, "no Returns section"
