"""The same seed gives the same bytes: every file of a seeded simulation (CSV, NPZ, PNG, SVG,
JSON), and matplotlib's SVG (salted ids, no date)."""

from __future__ import annotations

import numpy as np

from ttdesign.cli import main

SIM = ["simulate", "--rate", "2", "--duration", "0.2", "--quiet"]


def test_seeded_simulation_is_byte_identical(tmp_path, capsys):
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        assert main([*SIM, "--seed", seed, "--out", str(tmp_path / name)]) == 0
    capsys.readouterr()
    files = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert {"signals.csv", "signals.npz", "simulation.png", "simulation.svg", "run.json"} <= set(files)
    for name in files:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    # Another seed, other noise: the signals differ (so the comparison above can fail).
    assert (tmp_path / "a" / "signals.csv").read_bytes() != (tmp_path / "c" / "signals.csv").read_bytes()
    with np.load(tmp_path / "a" / "signals.npz") as npz:
        assert npz["time"].shape[0] == npz["state"].shape[0] > 100  # 0.2 s at 1024 Hz


def test_same_figure_same_svg_and_png(tmp_path):
    import matplotlib.pyplot as plt

    from ttdesign.report.pipeline import write_figure

    def figure():
        fig, ax = plt.subplots()
        ax.plot([0, 1, 2], [1, 0, 1], label="a")
        ax.fill_between([0, 1, 2], [0, 0, 0], [1, 1, 1], alpha=0.2)  # clip paths carry hashed ids
        ax.legend()
        return fig

    (tmp_path / "one").mkdir()
    (tmp_path / "two").mkdir()
    first = write_figure(tmp_path / "one", "f", figure())
    second = write_figure(tmp_path / "two", "f", figure())
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name
    assert b"<dc:date>" not in first[1].read_bytes()


def test_a_laid_out_figure_is_drawn_once_per_file_with_the_bytes_of_savefigs_two_draws(monkeypatch):
    """``tight_layout`` leaves a placeholder layout engine, for which ``savefig`` draws the
    figure once without output before the draw it saves; :func:`figure_bytes` takes the engine
    off, so each file is one draw, and the bytes are the ones matplotlib's own two draws give."""
    import io

    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    from ttdesign.report.pipeline import _SVG_RC, figure_bytes

    def figure():  # log axes (mathtext tick labels, minor ticks), titles, a legend: laid out
        fig, axes = plt.subplots(2, 2, figsize=(6, 4))
        for k, ax in enumerate(axes.flat):
            ax.loglog([1e-3, 1.0, 200.0], [1.0 + k, 0.1, 0.5], marker="o", label=f"axis {k}")
            ax.set_title(f"axis {k}")
            ax.legend(fontsize=7)
        fig.tight_layout()
        return fig

    draws = []
    original = Figure.draw
    monkeypatch.setattr(Figure, "draw", lambda self, renderer: (draws.append(1), original(self, renderer))[1])
    ours = figure_bytes(figure())
    assert len(draws) == 2  # one per file
    fig = figure()
    assert isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine)
    theirs = {}
    for ext in ("png", "svg"):
        buffer = io.BytesIO()
        with matplotlib.rc_context(_SVG_RC):
            fig.savefig(buffer, format=ext, metadata={"Date": None} if ext == "svg" else None)
        theirs[ext] = buffer.getvalue()
    plt.close(fig)
    assert len(draws) == 2 + 4  # matplotlib's own: two per file
    assert ours == theirs
