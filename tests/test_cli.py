"""The command line: JSON fields, bad input (one line, exit 2), design show, report folder."""

import json
import subprocess
import sys
import tomllib

import pytest

from ttdesign.cli import main
from ttdesign.design import design_to_dict, load_design
from ttdesign.report.console import _rate_span


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_pointing_json(capsys):
    code, out, _ = run(capsys, "pointing", "--encoder", "1", "--orthogonality", "1", "--wobble", "1", "--json")
    assert code == 0
    data = json.loads(out)
    for key in (
        "max_average_pointing_error_arcsec",
        "eq4_literal_arcsec",
        "certified_upper_bound_arcsec",
        "worst_case_angles_deg",
        "worst_case_signs",
        "sensitivity_arcsec_per_arcsec",
    ):
        assert key in data
    assert round(data["max_average_pointing_error_arcsec"], 1) == 6.4
    assert data["certified_upper_bound_arcsec"] >= data["max_average_pointing_error_arcsec"]
    assert set(data["worst_case_angles_deg"]) == {"outer", "middle", "inner"}
    assert len(data["sensitivity_arcsec_per_arcsec"]["orthogonality"]) == 3


def test_pointing_per_axis_values(capsys):
    _, out, _ = run(
        capsys, "pointing", "--encoder", "0.01,0.02,0.03", "--orthogonality", "0", "--wobble", "0", "--json"
    )
    data = json.loads(out)
    assert data["inputs_arcsec"]["encoder"] == pytest.approx([0.01, 0.02, 0.03])
    assert data["max_average_pointing_error_arcsec"] == pytest.approx((0.04**2 + 0.02**2) ** 0.5, rel=1e-6)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["pointing", "--wobble", "-0.1"], "pointing.wobble_arcsec: got -0.1; allowed"),
        (["pointing", "--encoder", "nan"], "pointing.encoder_arcsec: got nan"),
        (["pointing", "--set", "pointing.speed=3"], "unknown key pointing.speed"),
        (["design", "show", "--set", "structure.skin_thickness_in=1 ft-lb"], "wrong unit 'ft-lb'"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv, match):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert match in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_design_show_round_trips(capsys, tmp_path):
    code, out, _ = run(capsys, "design", "show", "--set", "pointing.wobble_arcsec=0.03")
    assert code == 0
    shown = tomllib.loads(out)
    assert shown == design_to_dict(load_design(overrides=["pointing.wobble_arcsec=0.03"]))
    path = tmp_path / "shown.toml"
    path.write_text(out)
    assert load_design(path) == load_design(overrides=["pointing.wobble_arcsec=0.03"])


def test_report_bad_design_leaves_no_folder(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[pointing]\nwobble_arcsec = -1\n")
    code, _, err = run(capsys, "report", "--design", str(bad), "--out", str(tmp_path / "rep"))
    assert code == 2 and "pointing.wobble_arcsec" in err
    assert not (tmp_path / "rep").exists()
    assert list(tmp_path.iterdir()) == [bad]


def test_console_script_runs():
    result = subprocess.run(
        [sys.executable, "-m", "ttdesign.cli", "pointing", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(result.stdout)["meets_goal"] is False


#: What a command's start-up must not pay for when it does not use it.
HEAVY = ("pydrake", "scipy", "matplotlib", "distributed", "numpy")


def _loaded_after(argv: list[str]) -> set[str]:
    """The heavy packages a fresh interpreter has imported after ``ttdesign argv``."""
    code = (
        "import sys, contextlib, io\n"
        "from ttdesign.cli import main\n"
        f"with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()): main({argv!r})\n"
        f"print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(result.stdout.split())


def test_help_and_argument_errors_import_no_model():
    """``--help``, a subcommand's help and an argument error need no model (issue: start-up)."""
    assert _loaded_after(["--help"]) == set()
    assert _loaded_after(["tune", "--help"]) == set()
    assert _loaded_after(["nosuch"]) == set()
    assert _loaded_after(["design", "show"]) == set()


def test_pointing_imports_neither_the_diagram_nor_the_plots():
    assert "matplotlib" not in _loaded_after(["pointing"]) and "scipy" not in _loaded_after(["pointing"])


def test_unstable_loop_is_one_line_not_a_traceback(capsys):
    """Slip rings' falling friction makes the linearized loop unstable at 0.001 deg/s."""
    code = main(["rate", "--axis", "inner", "--rate", "0.001", "--set", "signal_transmission.type=slip_rings"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "unstable" in err[0]


def test_a_span_of_one_rate_is_one_number():
    assert _rate_span([120.0, 120.0]) == "120"
    assert _rate_span([0.001, 3.42, 200.0]) == "0.001-200"


def test_synthesize_refuses_a_margin_out_of_range_before_any_work(capsys, tmp_path):
    code, _, err = run(capsys, "synthesize", "--margin", "0.9", "--out", str(tmp_path / "s"), "--quiet")
    assert code == 2 and err.count("\n") == 1 and "--margin" in err
    assert not (tmp_path / "s").exists()


def test_synthesize_with_nothing_within_the_cost_bound_is_exit_1_naming_why(capsys, tmp_path):
    """No combination costs less than 1 unit (the cheapest choices add up to more), so nothing
    is screened: exit 1, one line, no folder."""
    code, _, err = run(capsys, "synthesize", "--max-cost", "1", "--out", str(tmp_path / "s"), "--quiet")
    assert code == 1 and err.count("\n") == 1
    assert "no candidate within the bounds meets every Table 10 line" in err and "max cost 1" in err
    assert not (tmp_path / "s").exists()
