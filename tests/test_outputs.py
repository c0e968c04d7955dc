"""Output paths: a command never deletes, replaces or moves what it did not write; every
output path is checked before the work; no temporary survives a failure or an interrupt."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ttdesign.cli import main
from ttdesign.cli.common import design_of
from ttdesign.cli.parser import build_parser
from ttdesign.cli.sweep import _sweep_spec
from ttdesign.report import outputs
from ttdesign.report.outputs import MARKER, OutputError, atomic_write, check_output_folder, output_folder
from ttdesign.report.simulated_sweep import MARKER as SWEEP_MARKER
from ttdesign.report.simulated_sweep import SweepFolder

SIM = ["simulate", "--rate", "1", "--duration", "0.05", "--quiet"]


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file below ``folder``: its bytes and modification time."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns) for p in folder.rglob("*") if p.is_file()
    }


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if the simulation starts (the checks must come first)."""
    import ttdesign.cli.simulate as sim  # the name the command calls

    def refuse(*args, **kwargs):
        raise AssertionError("the simulation started before the output path was checked")

    monkeypatch.setattr(sim, "simulate", refuse)


def test_user_folder_is_kept_and_refused_up_front(capsys, tmp_path, no_simulation):
    user = tmp_path / "results"
    user.mkdir()
    (user / "notes.txt").write_text("my own notes")
    (user / "sub").mkdir()
    (user / "sub" / "data.csv").write_text("1,2\n")
    before = snapshot(user)
    code, _, err = run(capsys, *SIM, "--out", str(user))
    assert code == 2
    line = one_line(err)
    assert str(user) in line and "notes.txt" in line and "did not write" in line
    assert snapshot(user) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_file_at_out_is_refused(capsys, tmp_path, no_simulation):
    path = tmp_path / "results"
    path.write_text("a file, not a folder")
    code, _, err = run(capsys, *SIM, "--out", str(path))
    assert code == 2 and "is a file" in one_line(err)
    assert path.read_text() == "a file, not a folder"
    assert [p.name for p in tmp_path.iterdir()] == ["results"]


def test_report_refuses_a_user_folder_before_any_section(capsys, tmp_path, monkeypatch):
    from ttdesign.report import pipeline

    def refuse(*args, **kwargs):
        raise AssertionError("a section ran before the output path was checked")

    monkeypatch.setattr(pipeline, "_compute_sections", refuse)
    user = tmp_path / "report"
    user.mkdir()
    (user / "thesis.tex").write_text("\\documentclass{article}")
    code, _, err = run(capsys, "report", "--out", str(user), "--quiet")
    assert code == 2 and "thesis.tex" in one_line(err)
    assert (user / "thesis.tex").read_text() == "\\documentclass{article}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no cache folder either


@pytest.mark.parametrize("flag", ["--out", "--cache"])
def test_report_checks_out_and_cache_paths(capsys, tmp_path, monkeypatch, flag):
    from ttdesign.report import pipeline

    monkeypatch.setattr(pipeline, "_compute_sections", lambda *a, **k: pytest.fail("computed"))
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    argv = ["report", "--quiet", "--out", str(tmp_path / "rep"), "--cache", str(tmp_path / "cache")]
    argv[argv.index(flag) + 1] = str(blocker / "inside")
    code, _, err = run(capsys, *argv)
    assert code == 2 and flag in one_line(err) and "is a file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocker"]


def test_cache_inside_the_report_folder_is_refused(capsys, tmp_path):
    code, _, err = run(capsys, "report", "--quiet", "--out", str(tmp_path / "r"), "--cache", str(tmp_path / "r" / "c"))
    assert code == 2 and "--cache" in one_line(err)
    assert list(tmp_path.iterdir()) == []


def test_folder_ttdesign_wrote_is_replaced_and_its_old_files_only_are_removed(capsys, tmp_path):
    out = tmp_path / "sim"
    assert run(capsys, "sweep", "--out", str(out))[0] == 0  # an earlier job's files
    earlier = snapshot(out)
    assert run(capsys, *SIM, "--out", str(out))[0] == 0
    first = snapshot(out)
    assert MARKER in first and "signals.csv" in first and not set(earlier) - {MARKER} & set(first)
    assert run(capsys, *SIM, "--out", str(out), "--seed", "7")[0] == 0
    second = snapshot(out)
    assert set(second) == set(first)
    assert second["signals.csv"][0] != first["signals.csv"][0]  # another seed, other signals
    assert [p.name for p in tmp_path.iterdir()] == ["sim"]  # no temporary left beside it


def test_a_copied_marker_does_not_make_the_users_files_ours(capsys, tmp_path, no_simulation):
    """A marker copied from a folder ttdesign wrote, edited to list the user's files, or one
    whose file changed since: those files are the user's, refused and never deleted."""
    made = tmp_path / "made"
    assert run(capsys, "sweep", "--out", str(made))[0] == 0
    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("my notes")
    (user / "data.csv").write_text("1,2\n")
    marker = (made / MARKER).read_text()
    listed = next(iter(json.loads(marker)["files"]))
    (user / MARKER).write_text(marker.replace(listed, "notes.txt"))
    before = snapshot(user)
    code, _, err = run(capsys, *SIM, "--out", str(user))
    assert code == 2 and "notes.txt" in one_line(err) and snapshot(user) == before
    # A file ttdesign wrote, then changed by the user, is the user's now.
    (made / listed).write_bytes(b"edited by hand")
    code, _, err = run(capsys, *SIM, "--out", str(made))
    assert code == 2 and listed in one_line(err) and (made / listed).read_bytes() == b"edited by hand"


def test_user_file_added_to_a_marked_folder_is_kept(capsys, tmp_path):
    out = tmp_path / "sim"
    assert run(capsys, *SIM, "--out", str(out))[0] == 0
    (out / "my_analysis.py").write_text("print(1)\n")
    before = snapshot(out)
    code, _, err = run(capsys, *SIM, "--out", str(out))
    assert code == 2 and "my_analysis.py" in one_line(err)
    assert snapshot(out) == before


def test_out_dot(capsys, tmp_path, monkeypatch):
    """'.': refused where the working folder holds the user's files; written in place (twice)
    where it is empty; never a temporary folder left."""
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "paper.pdf").write_bytes(b"%PDF")
    monkeypatch.chdir(busy)
    code, _, err = run(capsys, *SIM, "--out", ".")
    assert code == 2 and "paper.pdf" in one_line(err)
    assert sorted(os.listdir(busy)) == ["paper.pdf"]
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.chdir(empty)
    for _ in range(2):
        assert run(capsys, *SIM, "--out", ".")[0] == 0
        names = sorted(os.listdir(empty))
        assert names == sorted([MARKER, "run.json", "signals.csv", "signals.npz", "simulation.png", "simulation.svg"])
    assert sorted(os.listdir(tmp_path)) == ["busy", "empty"]


def test_unwritable_parent_is_refused_before_the_work(capsys, tmp_path, no_simulation):
    # A path below a regular file cannot be made, by anyone (also root).
    (tmp_path / "file").write_text("x")
    code, _, err = run(capsys, *SIM, "--out", str(tmp_path / "file" / "sub" / "out"))
    assert code == 2 and "is a file, not a folder" in one_line(err)
    # A folder the process may not write in: /proc for root, a read-only folder otherwise.
    if os.geteuid() == 0:
        target = "/proc/ttdesign-test/out"
    else:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o555)
        target = str(locked / "out")
    code, _, err = run(capsys, *SIM, "--out", target)
    assert code == 2 and "cannot write in" in one_line(err)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "locked") == ["file"]


def test_svg_and_write_replace_only_their_own_files(capsys, tmp_path):
    user_svg = tmp_path / "logo.svg"
    user_svg.write_text("<svg>mine</svg>")
    code, _, err = run(capsys, "diagram", "--svg", str(user_svg))
    assert code == 2 and "not written by ttdesign" in one_line(err)
    assert user_svg.read_text() == "<svg>mine</svg>"
    ours = tmp_path / "diagram.svg"
    assert run(capsys, "diagram", "--svg", str(ours), "--depth", "0")[0] == 0
    first = ours.read_bytes()
    assert run(capsys, "diagram", "--svg", str(ours), "--depth", "0")[0] == 0  # ours: replaced
    assert ours.read_bytes() == first  # the same Diagram, the same bytes
    user_toml = tmp_path / "mine.toml"
    user_toml.write_text('name = "mine"\n')
    code, _, err = run(capsys, "tune", "--axis", "inner", "--write", str(user_toml), "--quiet")
    assert code == 2 and "--write" in one_line(err) and "not written by ttdesign" in err
    assert user_toml.read_text() == 'name = "mine"\n'
    for flag in ("--svg", "--write"):
        argv = ["diagram", "--svg", ""] if flag == "--svg" else ["tune", "--write", "", "--quiet"]
        code, _, err = run(capsys, *argv)
        assert code == 2 and flag in one_line(err) and "empty" in err


def test_failure_mid_write_leaves_the_old_folder_and_no_temporary(tmp_path):
    out = tmp_path / "out"
    with output_folder(out) as tmp:
        atomic_write(tmp / "a.csv", "1\n")
    before = snapshot(out)
    for error in (RuntimeError("disk full"), KeyboardInterrupt()):
        with pytest.raises(type(error)), output_folder(out) as tmp:
            atomic_write(tmp / "a.csv", "2\n")
            atomic_write(tmp / "b.csv", "3\n")
            raise error
        assert snapshot(out) == before
        assert sorted(os.listdir(out)) == sorted([MARKER, "a.csv"])
        assert os.listdir(tmp_path) == ["out"]
    # A new folder: nothing at all is left, not even the parents it made.
    with pytest.raises(KeyboardInterrupt), output_folder(tmp_path / "new" / "deep") as tmp:
        atomic_write(tmp / "a.csv", "1\n")
        raise KeyboardInterrupt
    assert os.listdir(tmp_path) == ["out"]


def test_interrupt_while_a_file_is_written_leaves_no_temporary(tmp_path, monkeypatch):
    """A Ctrl-C during the write of one file is held back until the file is whole, then
    delivered; the file is either absent or complete."""
    real = os.replace

    def replace_with_ctrl_c(src, dst):
        # Pressed while the file is being put in place: the handler in place runs now. (A real
        # signal's Python handler runs at the interpreter's next check, which under load and
        # with other threads alive came after the write had ended: the test failed in full
        # runs on fresh clones, never alone.)
        signal.getsignal(signal.SIGINT)(signal.SIGINT, None)
        real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", replace_with_ctrl_c)
    # Python's own Ctrl-C handler, as a command line has it: in full runs on fresh clones the
    # handler in place when this test ran did not raise (SIGINT ignored, or another library's;
    # what installed it was not found: tests a-o run alone leave the default), and a Ctrl-C
    # that the process ignores tests nothing.
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            atomic_write(tmp_path / "a.csv", "x" * 100_000)
    finally:
        signal.signal(signal.SIGINT, before)
    monkeypatch.setattr(outputs.os, "replace", real)
    assert os.listdir(tmp_path) == ["a.csv"] and (tmp_path / "a.csv").read_text() == "x" * 100_000


def test_swallowed_interrupt_still_stops_the_command(capsys, tmp_path, monkeypatch):
    """A library that catches the KeyboardInterrupt does not make the command finish: the
    interrupt was noted, the folder is not committed, the status is 130."""
    import ttdesign.cli.simulate as sim  # the name the command calls

    real = sim.simulate

    def swallowing(*args, **kwargs):
        try:
            signal.raise_signal(signal.SIGINT)
            time.sleep(0.1)
        except KeyboardInterrupt:
            pass  # what a careless library does
        return real(*args, **kwargs)

    monkeypatch.setattr(sim, "simulate", swallowing)
    code, _, err = run(capsys, *SIM, "--out", str(tmp_path / "out"))
    assert code == 130 and "interrupted" in one_line(err)
    assert list(tmp_path.iterdir()) == []


def test_check_output_folder_messages():
    with pytest.raises(OutputError, match="--out: empty path"):
        check_output_folder("  ")


#: ``ttdesign`` as its console script runs it (not ``python -m``: see ``ttdesign/cli/__main__.py``).
TTDESIGN = [sys.executable, "-c", "import sys; from ttdesign.cli import main; sys.exit(main(sys.argv[1:]))"]


def _interrupt(argv: list[str], cwd: Path, after: float) -> tuple[int, float, str]:
    """Run ``ttdesign argv`` in its own session, Ctrl-C its process group after ``after`` s."""
    proc = subprocess.Popen(
        [*TTDESIGN, *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    time.sleep(after)
    start = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, time.monotonic() - start, err.decode()


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--rate", "1", "--duration", "3000", "--quiet", "--out", "out"],
        ["report", "--no-tune", "--quiet", "--out", "out", "--samples", "20000"],  # the process pool
    ],
    ids=["simulate", "report-pool"],
)
def test_ctrl_c_ends_the_command_fast_with_one_line_and_nothing_written(tmp_path, argv):
    code, seconds, err = _interrupt(argv, tmp_path, after=8.0)
    assert code == 130, err
    assert seconds < 3.0
    assert err.strip().splitlines() == ["ttdesign: interrupted; nothing half-written"]
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != ".ttdesign-cache"]
    assert leftovers == []
    for entry in (tmp_path / ".ttdesign-cache").glob(".*"):  # whole cache entries only: no temporaries
        assert entry.name == outputs.CACHE_MARKER


#: Commands that write, interrupted while they may still be importing (issue: an early Ctrl-C).
EARLY = {
    "simulate": ["simulate", "--rate", "10", "--duration", "300", "--quiet", "--out", "out"],
    "tune-write": ["tune", "--axis", "inner", "--quiet", "--write", "tuned.toml"],
    "sweep-simulate": [
        "sweep", "--method", "simulate", "--axis", "inner", "--rates", "0.01,50", "--workers", "2", "--quiet",
        "--out", "out",
    ],
}  # fmt: skip


@pytest.mark.parametrize("after", [0.5, 1.0, 2.0, 3.0])
@pytest.mark.parametrize("name", sorted(EARLY))
def test_ctrl_c_in_the_first_seconds_is_130_and_nothing_written(tmp_path, name, after):
    """The Ctrl-C handler is in place before the command's modules are imported (its imports
    take seconds): an interrupt at any moment stops it, exit 130, one line, nothing
    half-written: no file, except that the checkpointing simulated sweep may have saved its
    first checkpoint by then on a fast machine (it did at 3 s once start-up got faster), and
    then its folder is whole: one that ``--resume`` continues (:func:`_assert_resumable`)."""
    code, seconds, err = _interrupt(EARLY[name], tmp_path, after=after)
    assert code == 130, err
    assert err.strip().splitlines()[-1] == "ttdesign: interrupted; nothing half-written"
    assert seconds < 10.0
    left = sorted(p.name for p in tmp_path.iterdir())
    if name == "sweep-simulate" and left == ["out"]:
        _assert_resumable(EARLY[name], tmp_path / "out")
    else:
        assert left == []


def _assert_resumable(argv: list[str], folder: Path) -> None:
    """``folder`` is a whole checkpoint folder of the sweep ``argv`` runs: its marker, its
    checkpoints and no temporary file, accepted by ``--resume`` with the same options (the
    marker's key), every checkpoint readable."""
    names = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))
    assert SWEEP_MARKER in names and "checkpoints" in names, names
    assert not [n for n in names if n.rsplit("/", 1)[-1].startswith(".") and n != SWEEP_MARKER], names
    args = build_parser().parse_args([*argv, "--resume"])
    design = design_of(args)
    store = SweepFolder(folder, design, _sweep_spec(args, design), resume=True)
    saved = [n for n in names if n.startswith("checkpoints/")]
    assert saved and all(store.latest(point, run) is not None for point, run in store._latest), names
