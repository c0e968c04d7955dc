"""Every input through the command line, in process: every schema key and every command-line
number with valid and invalid values; the result is exit 0, or exit 2 with one line naming the
key, never a traceback (property-based, hypothesis)."""

from __future__ import annotations

import contextlib
import json
import math
import re
import tomllib
from importlib.resources import files
from unittest import mock

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from ttdesign.cli import main
from ttdesign.design import load_design
from ttdesign.design.schema import AXES, leaf_specs

LEAVES = leaf_specs(load_design())
KEYS = sorted(LEAVES)


def _file_keys(table: dict, prefix: str = ""):
    for k, v in table.items():
        if isinstance(v, dict):
            yield from _file_keys(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}"


def test_every_schema_key_is_covered():
    """The keys walked here are exactly the ones the shipped default design file writes."""
    shipped = tomllib.loads(files("ttdesign").joinpath("data/default_design.toml").read_text())
    assert KEYS == sorted(_file_keys(shipped))
    assert {"pointing.wobble_arcsec", "simulation.seed", "name", "sensor.inductosyn.calibrated"} <= set(KEYS)


def _number(spec, valid: bool):
    lo = spec.lo if spec.lo is not None else -1e6
    hi = spec.hi if spec.hi is not None else 1e6
    if spec.kind == "integer":
        inside = st.integers(int(lo), int(hi))
        outside = st.one_of(
            *([st.integers(int(lo) - 10**6, int(lo) - 1)] if spec.lo is not None else []),
            *([st.integers(int(hi) + 1, int(hi) + 10**6)] if spec.hi is not None else []),
            st.sampled_from(["1.5", "nan", '"x"', "true"]),
        )
        return inside.map(str) if valid else outside.map(str)
    inside = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    outside = st.one_of(
        *(
            [st.floats(max_value=lo, exclude_max=True, allow_nan=False).filter(lambda x: x < lo)]
            if spec.lo is not None
            else []
        ),
        *(
            [st.floats(min_value=hi, exclude_min=True, allow_nan=False).filter(lambda x: x > hi)]
            if spec.hi is not None
            else []
        ),
        st.sampled_from(["nan", "inf", "-inf", '"1 furlong"', '"abc"', "true"]),
    )
    return inside.map(repr) if valid else outside.map(lambda v: v if isinstance(v, str) else repr(v))


def values(key: str, valid: bool) -> st.SearchStrategy[str]:
    """``--set`` values for ``key``: inside its range (valid) or not."""
    spec = LEAVES[key]
    if spec.kind in ("quantity", "integer"):
        return _number(spec, valid)
    if spec.kind == "axes":
        one = _number(spec, True)
        if valid:
            return st.one_of(one, st.lists(one, min_size=3, max_size=3).map(",".join))
        bad = _number(spec, False).filter(
            lambda v: v.startswith(("-", "0", "1", "2", "3", "4", "5", "6", "7", "8", "9"))
        )
        return st.one_of(
            st.lists(one, min_size=2, max_size=2).map(",".join),
            st.tuples(one, bad, one).map(",".join),
            _number(spec, False),
        )
    if spec.kind == "list":
        one = _number(spec, True)
        n = spec.length
        if n is None:  # any length: a rule between keys may refuse it (and then names them all)
            if valid:
                return st.lists(one, max_size=4).map(lambda v: "[" + ",".join(v) + "]")
            return st.one_of(st.just("[nan]"), st.just('["abc"]'), st.just("3"))
        if valid:
            return st.lists(one, min_size=n, max_size=n).map(lambda v: "[" + ",".join(v) + "]")
        return st.one_of(
            st.lists(one, min_size=n + 1, max_size=n + 1).map(lambda v: "[" + ",".join(v) + "]"),
            st.just("[" + ",".join(["-1"] * n) + "]"),
            st.just("3"),
        )
    if spec.kind == "choice":
        return st.sampled_from(spec.choices) if valid else st.sampled_from(["not_a_choice", "1", "true"])
    if spec.kind == "flag":
        return st.sampled_from(["true", "false"]) if valid else st.sampled_from(["1", "yes", '"true"'])
    if spec.kind == "text":
        text = st.text(st.characters(exclude_categories=("Cs",)), max_size=30)
        return (
            text.map(lambda t: '"' + t.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"')
            if valid
            else st.sampled_from(["1", "true", "[1, 2]"])
        )
    raise AssertionError(spec.kind)


def check(capsys, argv: list[str], key: str, valid: bool) -> None:
    code = main(argv)
    out = capsys.readouterr()
    assert "Traceback" not in out.err and "Failure at" not in out.err
    if code == 0:
        assert valid, f"{argv}: accepted an invalid value"
        return
    lines = out.err.strip().splitlines()
    assert code == 2 and len(lines) == 1, (argv, code, out.err)
    assert key in lines[0] and lines[0].startswith("ttdesign: error: "), lines[0]
    if valid:  # a valid value is refused only by a rule between keys, which names them all
        assert "allowed:" in lines[0] and " with " in lines[0], lines[0]


def command(key: str) -> list[str]:
    """The cheapest command that reads ``key``: the pointing analysis for pointing keys, the
    design's validation and TOML output for the others."""
    return ["pointing", "--json"] if key.startswith("pointing.") else ["design", "show"]


FAST = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FAST
@given(st.data())
def test_any_key_any_value_is_exit_0_or_one_line_naming_the_key(capsys, data):
    key = data.draw(st.sampled_from([k for k in KEYS if not k.startswith("pointing.")]), label="key")
    valid = data.draw(st.booleans(), label="valid")
    value = data.draw(values(key, valid), label="value")
    check(capsys, ["design", "show", "--set", f"{key}={value}"], key, valid)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_pointing_keys_through_the_pointing_analysis(capsys, data):
    key = data.draw(st.sampled_from([k for k in KEYS if k.startswith("pointing.") and "arcsec" in k]), label="key")
    valid = data.draw(st.booleans(), label="valid")
    value = data.draw(values(key, valid), label="value")
    if valid and LEAVES[key].kind in ("quantity", "axes"):  # keep the certified search short
        value = ",".join(repr(min(float(v), 10.0)) for v in value.split(","))
    check(capsys, ["pointing", "--json", "--set", f"{key}={value}"], key, valid)


@pytest.mark.parametrize("key", KEYS)
def test_each_key_at_and_beyond_its_range(capsys, key):
    """Every key, deterministically: its range's ends are accepted and read back by `design
    show`, a value past an end (or of the wrong kind) is one line naming the key."""
    spec = LEAVES[key]
    cases: list[tuple[str, bool]] = []
    if spec.kind in ("quantity", "integer", "axes", "list"):
        n = spec.length or 1
        for end, valid in ((spec.lo, True), (spec.hi, True)):
            if end is not None:
                one = str(int(end)) if spec.kind == "integer" else repr(float(end))
                cases.append(("[" + ",".join([one] * n) + "]" if spec.kind == "list" else one, valid))
        if spec.lo is not None:
            below = spec.lo - max(1.0, abs(spec.lo))
            one = str(int(below)) if spec.kind == "integer" else repr(below)
            cases.append(("[" + ",".join([one] * n) + "]" if spec.kind == "list" else one, False))
        cases.append(('"twelve"', False))
    elif spec.kind == "choice":
        cases += [(c, True) for c in spec.choices] + [("nope", False)]
    elif spec.kind == "flag":
        cases += [("true", True), ("false", True), ("1", False)]
    else:
        cases += [('"a\\nb \\" c"', True), ("1", False)]
    for value, valid in cases:
        argv = ["design", "show", "--set", f"{key}={value}"]
        code = main(argv)
        out = capsys.readouterr()
        if valid and code == 0:
            shown = tomllib.loads(out.out)
            for part in key.split("."):
                shown = shown[part]
            expected = value if spec.kind == "choice" else tomllib.loads(f"v = {value}")["v"]
            if spec.kind == "axes":
                expected = [expected] * 3
            if isinstance(expected, float) or (isinstance(expected, list) and isinstance(expected[0], float)):
                assert shown == pytest.approx(expected, rel=1e-13, abs=1e-300), (key, value)
            else:
                assert shown == expected, (key, value)
            continue
        lines = out.err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and key in lines[0], (key, value, code, out.err)
        if valid:  # only a rule between keys may refuse a value inside the key's range
            assert " with " in lines[0], (key, value, lines[0])


def test_cross_key_rules_name_both_keys(capsys):
    for override, other in (
        ("rate_test.rate_min_dps=300", "rate_test.rate_max_dps"),
        ("structure.inner_square_hole_in=40", "structure.inner_od_in"),
        ("structure.middle_od_in=50", "structure.outer_id_in"),
        ("structure.skin_thickness_in=5", "structure.outer_od_in"),
        ("budget.rate_caps.phi3=1e-5", "budget.rate_floors.phi3"),
        ("structure.test_package_cube_in=13", "structure.inner_square_hole_in"),
    ):
        key = override.split("=")[0]
        assert main(["design", "show", "--set", override]) == 2
        line = capsys.readouterr().err.strip()
        assert "\n" not in line and key in line and other in line, line


def test_shells_the_rules_allow_have_positive_mass():
    """The structure rules are what keeps every shell a solid: at the edge of each rule the
    masses are positive (the spherical skin's closed form, a thick shell minus openings)."""
    from ttdesign.models.structure import mass_properties

    for overrides in (
        ["structure.inner_square_hole_in=15.97"],  # sqrt(2) (a + 1) <= 25
        ["structure.skin_thickness_in=3", "structure.outer_id_in=48", "structure.outer_od_in=60"],
        ["structure.middle_od_in=48", "structure.outer_id_in=48", "structure.outer_od_in=50"],
    ):
        try:
            design = load_design(overrides=overrides)
        except Exception:
            continue
        assert all(p.mass > 0 for p in mass_properties(design).values()), overrides


# -- command-line numbers ----------------------------------------------------------------------


class _Reached(Exception):
    """The command got past its checks to the work (stubbed)."""


#: (argv with the value replaced by {}, the flag, where the work starts)
OPTIONS = [
    (
        ["simulate", "--rate", "{}", "--duration", "1", "--out", "o", "--quiet"],
        "--rate",
        "ttdesign.cli.simulate.simulate",
    ),
    (
        ["simulate", "--rate", "1", "--duration", "{}", "--out", "o", "--quiet"],
        "--duration",
        "ttdesign.cli.simulate.simulate",
    ),
    (
        ["simulate", "--rate", "1", "--duration", "1", "--seed", "{}", "--out", "o", "--quiet"],
        "--seed",
        "ttdesign.cli.simulate.simulate",
    ),
    (["rate", "--rate", "{}"], "--rate", "ttdesign.cli.rate.RateAnalyzer"),
    (
        ["rate", "--rate", "1", "--method", "simulate", "--duration", "{}"],
        "--duration",
        "ttdesign.cli.rate.RateAnalyzer",
    ),
    (["rate", "--rate", "1", "--seed", "{}"], "--seed", "ttdesign.cli.rate.RateAnalyzer"),
    (["diagram", "--svg", "d.svg", "--depth", "{}"], "--depth", "ttdesign.cli.diagram.build_table_diagram"),
    (["report", "--workers", "{}", "--quiet"], "--workers", "ttdesign.cli.report.write_report"),
    (["report", "--samples", "{}", "--quiet"], "--samples", "ttdesign.cli.report.write_report"),
    (["report", "--seed", "{}", "--quiet"], "--seed", "ttdesign.cli.report.write_report"),
    (["budget", "pointing", "--goal", "{}"], "--goal", "ttdesign.cli.budget.allocate_pointing"),
    (["budget", "rate", "--goal", "{}"], "--goal", "ttdesign.cli.budget.allocate_rate"),
    (["calibrate", "inductosyn", "--seed", "{}"], "--seed", "ttdesign.cli.calibrate.inductosyn_table"),
    (["tune", "--goal", "{}", "--quiet"], "--goal", "ttdesign.cli.tune.tune"),
    (["tune", "--max-iterations", "{}", "--quiet"], "--max-iterations", "ttdesign.cli.tune.tune"),
    *(
        (
            ["sweep", "--method", "simulate", "--axis", "inner", "--rates", "50", flag, "{}", "--out", "o", "--quiet"],
            flag,
            "ttdesign.cli.sweep.check_servo_stable",
        )
        for flag in ("--precision", "--seed", "--workers", "--runs", "--segment-s", "--rates")
    ),
    *(
        (["synthesize", flag, "{}", "--out", "o", "--quiet"], flag, "ttdesign.cli.synthesize.synthesize")
        for flag in ("--margin", "--max-cost", "--workers")
    ),
    (["limit", "--axis", "inner", "--rates", "{}"], "--rates", "ttdesign.cli.limit.limit_study"),
    (["pointing", "--wobble", "{}"], "pointing.wobble_arcsec", "ttdesign.cli.pointing.design_worst_case"),
]
#: Texts that once gave a traceback, hung, or gave a message without the range (issue: hostile inputs).
HOSTILE = [
    *("", " ", "nan", "inf", "1e3", "0x10", "1 s", "20 ms", "1 furlong", "abc", "-0", "1_000"),
    *("-inf", "-nan", "-1e3", "1e308", "9" * 40, "[[[[[[[[[[1]]]]]]]]]]"),
    *("[" * 3000 + "]" * 3000, "1" + " " * 3000 + "a", "x" * 20_000),
]
TEXTS = st.one_of(
    st.integers(-(10**12), 10**12).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(HOSTILE),
    st.text(max_size=12),
)


def run_option(capsys, tmp_path, template, flag, work, text) -> tuple[int, str]:
    argv = [text if a == "{}" else a for a in template]
    argv = [str(tmp_path / a) if a in ("o", "d.svg") else a for a in argv]
    with contextlib.ExitStack() as stack:
        stack.enter_context(mock.patch(work, side_effect=_Reached("stub")))
        stack.enter_context(mock.patch.dict("os.environ", {"TTDESIGN_TRACEBACK": ""}))
        if template[0] == "report":
            argv += ["--out", str(tmp_path / "rep"), "--cache", str(tmp_path / "cache")]
        code = main(argv)
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    lines = out.err.strip().splitlines()
    assert len(lines) == 1, out.err
    if code == 2:
        assert flag in lines[0] and lines[0].startswith("ttdesign: error: "), lines[0]
    else:
        assert code == 1 and "_Reached" in lines[0], (argv, code, lines)
    return code, lines[0]


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(OPTIONS), text=TEXTS)
@example(case=OPTIONS[2], text="-1")
def test_any_option_value_is_one_line_naming_the_option_or_starts_the_work(capsys, tmp_path, case, text):
    template, flag, work = case
    run_option(capsys, tmp_path, template, flag, work, text)


@pytest.mark.parametrize(
    ("index", "text", "accepted"),
    [
        (2, "-1", False),  # a negative seed
        (2, "2147483648", False),  # beyond simulation.seed's range
        (2, "1.5", False),
        (2, "7", True),
        (1, "0.001", False),  # shorter than ten servo periods (9.8 ms)
        (1, "0.01", True),
        (1, "20 ms", True),
        (1, "3601", False),
        (0, "0", False),
        (0, "250", False),  # above rate_test.rate_max_dps
        (0, "-10", True),
        (6, "-1", False),
        (6, "0", True),
        (7, "0", False),
        (7, "2", True),
        (8, "0", False),
        (10, "1e5", True),
        (10, "0", False),
        (11, "-1", False),
        (14, "0", False),
    ],
)
def test_option_values_from_the_issue(capsys, tmp_path, index, text, accepted):
    template, flag, work = OPTIONS[index]
    code, line = run_option(capsys, tmp_path, template, flag, work, text)
    assert (code == 1) == accepted, line


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate"],
        ["rate", "--axis", "sideways", "--rate", "1"],
        ["nonsense"],
        [],
        ["pointing", "--frobnicate"],
        ["budget"],
        ["design", "show", "--set"],
    ],
)
def test_argparse_errors_are_one_line(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("ttdesign: error: "), err


def test_help_is_exit_0(capsys):
    assert main(["simulate", "--help"]) == 0
    assert "--duration" in capsys.readouterr().out


def test_design_show_reads_back_any_name(capsys, tmp_path):
    """A name with a newline, quotes, a backslash and non-ASCII text is written as TOML that
    reads back to the same design."""
    name = 'line one\nline "two" \\ ñ ☃'
    escaped = name.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    assert main(["design", "show", "--set", f'name="{escaped}"']) == 0
    text = capsys.readouterr().out
    assert tomllib.loads(text)["name"] == name
    path = tmp_path / "d.toml"
    path.write_text(text)
    assert load_design(path).name == name


def test_json_is_strict_and_plain(capsys):

    from ttdesign.report.strict_json import json_text

    text = json_text({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": -math.inf}})
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert data["a"] is None and data["b"] == [1.0, None] and data["c"]["d"] is None
    assert set(data["null_reasons"]) == {"a", "b[1]", "c.d"}
    assert main(["budget", "pointing"]) == 0
    out = capsys.readouterr().out
    assert "np.float64" not in out and "orthogonality_arcsec: [0.0161938, 0.00939962" in out


def test_axes_per_axis_error_names_the_axis(capsys):
    assert main(["design", "show", "--set", "pointing.wobble_arcsec=0.1,-1,0.1"]) == 2
    assert f"pointing.wobble_arcsec[{AXES[1]}]" in capsys.readouterr().err


def test_deep_nesting_and_long_texts_are_refused_at_parse_time(capsys, tmp_path):
    """A --set value nested 3000 deep, a design file of 5000 nested arrays, a value nested
    past MAX_NESTING, a 2 MB text: one line each naming where, never a RecursionError, and the
    line does not echo the value whole."""
    from ttdesign.design.files import MAX_NESTING, MAX_TEXT

    deep = tmp_path / "deep.toml"
    deep.write_text("name = " + "[" * 5000 + "]" * 5000 + "\n")
    cases = [
        (["design", "show", "--set", "name=" + "[" * 3000 + "]" * 3000], "name"),
        (["design", "show", "--design", str(deep)], str(deep)),
        (["design", "show", "--set", "name=" + "[" * (MAX_NESTING + 2) + "1" + "]" * (MAX_NESTING + 2)], "name"),
        (["design", "show", "--set", "name=" + "a" * 2_000_000], "name: got a text of 2000000 characters"),
        (["design", "show", "--set", "a" * 20_000], "--set: got an item of 20000 characters"),
        (["design", "show", "--set", "pointing.wobble_arcsec=" + "x" * (MAX_TEXT - 30)], "pointing.wobble_arcsec"),
    ]
    for argv, where in cases:
        assert main(argv) == 2, argv[-1][:40]
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
        line = err.strip()
        assert line.startswith("ttdesign: error: ") and where in line and len(line) < 600, line[:200]


@pytest.mark.parametrize(
    ("overrides", "first", "second"),
    [
        (["rate_test.rate_max_dps=1000"], "rate_test.rate_max_dps", "signal_transmission.roll_rings.max_rpm"),
        (
            ["signal_transmission.roll_rings.max_rpm=0"],
            "rate_test.rate_max_dps",
            "signal_transmission.roll_rings.max_rpm",
        ),
        (["servo.rate_command_word_bits=8"], "servo.rate_command_word_bits", "rate_test.rate_max_dps"),
        # 2 x 200 / 2^18 = 0.0015 deg/s: one count is coarser than the 0.001 deg/s resolution.
        (["servo.rate_command_word_bits=18"], "servo.rate_command_word_bits", "servo.rate_resolution_dps"),
    ],
)
def test_physically_inconsistent_settings_are_refused_naming_both_keys(capsys, overrides, first, second):
    """A rate range the rings cannot turn at (200 deg/s is 33.3 rpm; 1000 deg/s is 167), rings
    that cannot turn, a rate register too short to resolve the rate commands."""
    assert main(["design", "show", *(a for o in overrides for a in ("--set", o))]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith(f"ttdesign: error: {first}: got") and second in line, line


def test_consistent_neighbours_of_those_settings_pass(capsys):
    """19 bits resolve 0.001 deg/s at 200 deg/s (2 x 200 / 2^19 = 0.00076); slip rings turn at 1000 deg/s."""
    assert main(["design", "show", "--set", "servo.rate_command_word_bits=19"]) == 0
    over = ["--set", "rate_test.rate_max_dps=1000", "--set", "signal_transmission.type=slip_rings"]
    assert main(["design", "show", *over]) == 0
    capsys.readouterr()


def test_negative_numbers_are_values_whose_range_is_given(capsys):
    """``-inf``, ``-1e3`` and a per-axis list starting with a minus reach the value's check."""
    for argv, flag in (
        (["rate", "--rate", "-inf"], "--rate"),
        (["rate", "--rate", "-1e3"], "--rate"),
        (["pointing", "--wobble", "-0.1,0.1,0.1"], "pointing.wobble_arcsec"),
        (["simulate", "--rate", "1", "--duration", "-nan", "--out", "o"], "--duration"),
    ):
        assert main(argv) == 2
        line = capsys.readouterr().err.strip()
        assert line.startswith(f"ttdesign: error: {flag}") and "allowed:" in line, line


def test_a_simulated_rate_too_short_for_one_interval_says_so(capsys):
    """At 0.01 deg/s one degree takes 100 s: a 0.1 s record has no interval estimate, which the
    text says in words and the JSON as null with its reason."""
    argv = ["rate", "--axis", "inner", "--rate", "0.01", "--method", "simulate", "--duration", "0.1"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert not re.search(r"\bnan\b", out) and "no estimate (the record is shorter than one interval)" in out
    assert main([*argv, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["interval_rate_stability_ppm"] is None and "interval_rate_stability_ppm" in data["null_reasons"]


def test_the_limit_of_a_table_without_broadband_noise_is_zero(capsys):
    """Every broadband noise of the components at zero (the command's phi1, the drive's, the
    Inductosyn's drive and thermal noise; the limit reads the component models): no broadband
    noise reaches the plant, so any stabilizing loop reaches the limit's broadband part, 0 ppm
    (an answer, not a refusal)."""
    keys = (
        "rate_budget.phi1",
        "motor.noise_ftlb_rms",
        "sensor.inductosyn.drive_noise_arcsec_rms",
        "sensor.inductosyn.thermal_noise_arcsec_rms",
    )
    zero = [a for k in keys for a in ("--set", f"{k}=0")]
    assert main(["limit", "--axis", "inner", "--rates", "5", "--json", "--no-tune", "--no-margins", *zero]) == 0
    point = json.loads(capsys.readouterr().out)["axes"]["inner"]["points"][0]
    assert point["limit_ppm"] == 0.0


def test_a_loop_that_diverges_is_refused_before_the_sweep_folder(capsys, tmp_path):
    """Rate and position bandwidths of 400 and 200 Hz at a 1024 Hz servo: in range, but the
    discrete loop itself is unstable (|lambda| = 1.13 without any friction), so a simulation
    would diverge: exit 1 in one line, and no folder."""
    out = tmp_path / "sweep"
    argv = ["sweep", "--method", "simulate", "--axis", "inner", "--rates", "50", "--out", str(out), "--quiet"]
    over = ["--set", "servo.rate_bandwidth_hz=400", "--set", "servo.position_bandwidth_hz=200"]
    assert main([*argv, *over]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the servo loop itself" in err and "unstable" in err
    assert not out.exists()


@pytest.fixture
def garbage_peer():
    """A TCP server on loopback that answers any connection with bytes that are not Dask's (a
    length prefix of exabytes): the address of something that listens but is no scheduler."""
    import socket
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()

    def serve():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            with conn:
                conn.sendall(b"\xff" * 64)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    stop.set()
    thread.join()
    server.close()


@pytest.mark.parametrize("command", ["report", "synthesize", "sweep"])
def test_every_scheduler_is_checked_before_any_work_or_folder(capsys, tmp_path, garbage_peer, command):
    """A closed port, a malformed address and a peer that is not Dask: each refused in one line
    naming --scheduler, in seconds (the checks are bounded), with nothing made (not even the
    report's cache folder)."""
    import socket
    import time

    pytest.importorskip("distributed")
    with socket.create_server(("127.0.0.1", 0)) as probe:
        closed = f"tcp://127.0.0.1:{probe.getsockname()[1]}"  # free again once closed
    argv = {
        "report": ["report", "--quiet", "--out", str(tmp_path / "r")],
        "synthesize": ["synthesize", "--quiet", "--out", str(tmp_path / "s")],
        "sweep": [
            "sweep",
            "--method",
            "simulate",
            "--axis",
            "inner",
            "--rates",
            "50",
            "--quiet",
            "--out",
            str(tmp_path / "w"),
        ],
    }[command]
    for address in (closed, "::::", garbage_peer):
        start = time.monotonic()
        assert main([*argv, "--scheduler", address]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("ttdesign: error: --scheduler:"), err
        assert time.monotonic() - start < 20.0
        assert list(tmp_path.iterdir()) == []


def test_a_scheduler_that_stops_answering_is_lost_not_a_task_error():
    """While a scheduler runs, a task's own failure stays the task's; once it is gone, the
    failure is reported as the scheduler lost mid-run."""
    distributed = pytest.importorskip("distributed")
    from ttdesign.analysis.parallel import SchedulerError, check_scheduler, scheduler_lost

    cluster = distributed.LocalCluster(
        n_workers=1, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None
    )
    address = cluster.scheduler_address
    try:
        check_scheduler(address)
        assert scheduler_lost(ValueError("the task's own"), address) is None
    finally:
        cluster.close()
    lost = scheduler_lost(OSError("connection closed"), address)
    assert isinstance(lost, SchedulerError) and "lost mid-run" in str(lost)


@pytest.mark.parametrize("content", [b"\xff\xfe not text", b"{not json"])
def test_a_synthesis_summary_that_is_not_text_or_json_is_one_line(capsys, tmp_path, content):
    """``report --synthesis`` on a binary or broken file: the option, what was wrong, what is
    allowed (a file that does not decode has no ``strerror``: the decoding error is the reason)."""
    path = tmp_path / "summary.json"
    path.write_bytes(content)
    assert main(["report", "--out", str(tmp_path / "r"), "--synthesis", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ttdesign: error: --synthesis: got {path} (")
    assert "allowed: the summary.json that ttdesign synthesize wrote" in err[0]
    assert not (tmp_path / "r").exists()
