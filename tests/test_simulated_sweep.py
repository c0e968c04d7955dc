"""The simulated Fig. 6 sweep: agreement with the linear loop's exact value where the model is
linear, the same table whatever the scheduling (interrupted and resumed, a Dask cluster losing a
worker), and the command line's refusals. The estimator's own tests (its exact value, its
interval's coverage) are in test_control_variate.py.

The sweep points are the inner axis at 64 and 128 deg/s: roll rings sliding far above their
Stribeck velocity, the magnetic bearing's play element saturated (steady drag), and no sensor
quantizer in the budget view, so the Diagram is linear in its disturbances there and the
linear loop's value is its exact statistic. Small runs keep the tests short: precision 0.15,
5 runs, 4-s segments (one warm-up segment, then a pilot segment and an extension per run)."""

from __future__ import annotations

import math
import os
import signal

import numpy as np
import pytest

from ttdesign.cli import EXIT_INTERRUPTED, main
from ttdesign.report import simulated_sweep as writer
from ttdesign.report.simulated_sweep import MARKER

OPTIONS = ["--axis", "inner", "--rates", "64,128", "--precision", "0.15", "--runs", "5", "--segment-s", "4", "--quiet"]


def _sweep(out, *extra) -> int:
    return main(["sweep", "--method", "simulate", *OPTIONS, "--out", str(out), *extra])


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory):
    """The uninterrupted sweep on the local pool of two workers."""
    out = tmp_path_factory.mktemp("sweep") / "uninterrupted"
    assert _sweep(out, "--workers", "2") == 0
    return out


def _assert_same_table(out, reference) -> None:
    """The same table: the Markdown (every number through the report's formatter) byte for byte;
    the CSV's words exactly and its full-precision numbers to their rounding error. The numbers
    carry the last bits of BLAS's dot products, which change with the kernel, the thread count
    and the arrays' alignment in a long-lived process, and the control variate amplifies them:
    its variance is the plain one over ``variance_ratio`` (a difference of nearly equal sums), so
    a row's rounding error is up to ``64 eps variance_ratio`` relative (1.5e-7 at the ratio of
    about 1e7 here). A scheduling mistake (a segment lost, run twice or on another seed's
    noise) moves the simulated value by the order of its 95% interval, 3e-5 of it here, two
    hundred times that tolerance."""
    assert (out / "simulated_sweep.md").read_bytes() == (reference / "simulated_sweep.md").read_bytes()
    got, want = ((d / "simulated_sweep.csv").read_text().splitlines() for d in (out, reference))
    assert got[0] == want[0] and len(got) == len(want)
    header = want[0].split(",")
    for line, ref in zip(got[1:], want[1:], strict=True):
        row, expected = (dict(zip(header, x.split(","), strict=True)) for x in (line, ref))
        tol = 64 * np.finfo(float).eps * max(1.0, float(expected["variance_ratio"]))
        for key, value in expected.items():
            try:
                number = float(value)
            except ValueError:
                assert row[key] == value, key
                continue
            assert float(row[key]) == pytest.approx(number, rel=tol, abs=0.0, nan_ok=True), (key, row[key], value)


def test_linear_points_agree_with_the_closed_form(reference_table):
    rows = (reference_table / "simulated_sweep.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) == 3
    for line in rows[1:]:
        row = dict(zip(header, line.split(","), strict=True))
        simulated, ci, linear = (float(row[k]) for k in ("simulated_ppm", "ci95_ppm", "linear_ppm"))
        assert abs(simulated - linear) <= ci, row
        assert row["agrees"] == "yes" and row["nonlinear_cause"] == ""
        assert 0 < ci < 0.5 * linear  # an interval that says something
        # The linear loop is the Diagram's linearization: on the same noise their statistics
        # differ by far less than either varies (the nonlinearity here is the sensor
        # harmonics' slopes, parts in 10^6 of the angle error).
        assert float(row["variance_ratio"]) > 1e4, row
        # The closed form's Fig. 6 value adds the two once-per-revolution harmonics (gravity
        # and the sensor's A1) as independent; the simulation has one angle drive both.
        assert float(row["closed_form_ppm"]) == pytest.approx(linear, rel=0.01)
    assert (reference_table / "simulated_sweep.png").is_file()
    assert (reference_table / MARKER).is_file()


def test_interrupted_and_resumed_gives_the_same_table(reference_table, tmp_path, monkeypatch):
    """Ctrl-C after 17 checkpoints (of 30: the first point's pilots are done and its
    extensions set, the second point's half done), then --resume, in this process (one
    worker)."""
    out = tmp_path / "interrupted"
    saved = []
    original = writer.SweepFolder.save

    def interrupting(self, *args):
        original(self, *args)
        saved.append(args)
        if len(saved) == 17:
            raise KeyboardInterrupt

    monkeypatch.setattr(writer.SweepFolder, "save", interrupting)
    assert _sweep(out, "--workers", "1") == EXIT_INTERRUPTED  # one line, exit 130
    assert not (out / "simulated_sweep.csv").exists()
    assert len(list((out / "checkpoints").iterdir())) == 10  # the last checkpoint of each run only
    monkeypatch.setattr(writer.SweepFolder, "save", original)
    assert _sweep(out, "--workers", "1", "--resume") == 0
    _assert_same_table(out, reference_table)


def test_dask_cluster_losing_a_worker_gives_the_same_table(reference_table, tmp_path, monkeypatch):
    """A two-worker LocalCluster on 127.0.0.1; after the third checkpoint one worker process is
    killed (SIGKILL) while it runs a segment; Dask runs that segment again elsewhere."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        with distributed.Client(cluster, set_as_default=False) as client:
            pids = list(client.run(os.getpid).values())
        saved = []
        original = writer.SweepFolder.save

        def killing(self, *args):
            original(self, *args)
            saved.append(args)
            if len(saved) == 3:
                os.kill(pids[0], signal.SIGKILL)

        monkeypatch.setattr(writer.SweepFolder, "save", killing)
        out = tmp_path / "dask"
        assert _sweep(out, "--scheduler", cluster.scheduler_address) == 0
        with distributed.Client(cluster, set_as_default=False) as client:
            assert pids[0] not in client.run(os.getpid).values()  # the worker did die (its nanny restarted it)
    _assert_same_table(out, reference_table)


def test_unreachable_scheduler_is_one_line_before_any_work(tmp_path, capsys):
    out = tmp_path / "never"
    assert _sweep(out, "--scheduler", "tcp://127.0.0.1:9") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ttdesign: error: --scheduler:"), err
    assert not out.exists()


def test_folder_refusals(tmp_path, capsys):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert _sweep(foreign) == 2
    assert "not a folder of `ttdesign sweep --method simulate`" in capsys.readouterr().err
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]  # nothing touched
    ours = tmp_path / "ours"
    ours.mkdir()
    (ours / MARKER).write_text('{"key": "another sweep", "options": {}}\n')
    (ours / "checkpoints").mkdir()
    assert _sweep(ours) == 2
    assert "add --resume" in capsys.readouterr().err
    assert _sweep(ours, "--resume") == 2
    assert "another design or other options" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rates", "0.0001"], "--rates: got 0.0001 deg/s; allowed:"),
        (["--rates", "1,x"], "--rates: got 'x'"),
        (["--precision", "0"], "--precision: got 0; allowed: a finite number >= 0.001 and <= 0.5"),
        (["--segment-s", "nan"], "--segment-s: got nan; allowed: a finite number >= 0.000976562 s"),
        (["--segment-s", "1e308"], "--segment-s: got 1e+308; allowed:"),
        (["--seed", "1.5"], "--seed: got 1.5; allowed: an integer >= 0 and <= 2147483647"),
        (["--seed", "2147483648"], "--seed: got 2147483648; allowed:"),
        (["--workers", "100000"], "--workers: got 100000; allowed: an integer >= 1 and <= 256"),
        (["--runs", "abc"], "--runs: got 'abc'; allowed: an integer >= 1 and <= 1000"),
        (["--workers", "0"], "--workers: got 0; allowed: an integer >= 1"),
        (["--runs", "0"], "--runs: got 0; allowed: an integer >= 1 and <= 1000"),
    ],
)
def test_bad_options_are_one_line(tmp_path, capsys, args, message):
    code = main(["sweep", "--method", "simulate", *args, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not (tmp_path / "x").exists()


def test_simulate_options_need_the_simulate_method(tmp_path, capsys):
    assert main(["sweep", "--precision", "0.1", "--out", str(tmp_path / "x")]) == 2
    assert "--precision: only with --method simulate" in capsys.readouterr().err


def test_no_closed_form_where_the_linear_loop_is_unstable():
    """Slip rings at 0.001 deg/s: below the Stribeck velocity the linearized friction has a
    negative slope and the linear loop is unstable (|lambda| > 1), so there is no closed-form
    value and no control variate (the plain estimator remains, variance ratio 1); such a
    point never agrees, and the larger torque deviation names its cause."""
    from ttdesign.analysis.simulated_sweep import SUMS, Checkpoint, SweepSpec, plan_sweep, point_result
    from ttdesign.design import load_design, units

    design = load_design(overrides=["signal_transmission.type=slip_rings"])
    (plan,) = plan_sweep(design, SweepSpec((2,), (0.001 * units.DEG,), 0.2, 1, runs=3))
    assert math.isnan(plan.closed_form_ppm) and math.isnan(plan.torque_sensitivity)
    assert plan.surrogate is None and plan.linear_mean_square == 0.0
    sums = np.zeros(len(SUMS))
    sums[[2, 3, 4]] = [1e3, 1e-8, 4e-6]  # ring deviations 20 times the bearing's
    rng = np.random.default_rng(0)
    finals = []
    for k in range(3):
        blocks = np.zeros((plan.pilot_blocks + 4, 3))
        blocks[:, 0] = blocks[:, 1] = plan.sampling.block * 1e-16 * (1 + 0.1 * rng.random(blocks.shape[0]))
        finals.append(Checkpoint(0, np.zeros(1), np.zeros(0), np.zeros((2, 0)), sums * (1 + 0.1 * k), blocks))
    result = point_result(plan, finals)
    assert result.variance_ratio == 1.0 and result.mean_square == pytest.approx(1.05e-16, rel=0.05)
    assert not result.agrees and result.cause == "stick-slip"
