"""Figures of sim.hysteresis.plots, and the import hygiene of sim (no numba/matplotlib on import)."""

import subprocess
import sys

import numpy as np
import pytest

from sim.hysteresis import PreisachModel, loop_characteristics


def test_import_sim_is_light():
    code = ("import sys, sim, sim.hysteresis, sim.hysteresis.plots, sim.hysteresis.reference; "
            "print('numba' in sys.modules, 'matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_plot_loop_draws_the_record():
    pytest.importorskip("matplotlib")
    from sim.hysteresis.plots import plot_loop

    model = PreisachModel.gaussian(n=20)
    rec = model.major_loop(points=50)
    ax = plot_loop(rec.u, rec.y)
    line = ax.lines[0]
    np.testing.assert_array_equal(line.get_xdata(), rec.u)
    np.testing.assert_array_equal(line.get_ydata(), rec.y)
    # into given axes, batch = one line per trajectory, record.plot
    ax2 = plot_loop(np.stack([rec.u, rec.u]), np.stack([rec.y, -rec.y]), ax=ax)
    assert ax2 is ax and len(ax.lines) == 3
    assert rec.plot().lines
    assert plot_loop(rec.u, rec.y, color_by_time=True).collections
    with pytest.raises(ValueError, match="same shape"):
        plot_loop(rec.u, rec.y[:-1])


def test_loop_width_and_asymmetry_figures():
    pytest.importorskip("matplotlib")
    from sim.hysteresis.plots import (
        hysteresis_figure,
        plot_asymmetry,
        plot_density,
        plot_loop_width,
    )

    model = PreisachModel.gaussian(n=30, s_center=0.1)
    lc = loop_characteristics(model)
    ax = plot_loop_width(lc)
    np.testing.assert_allclose(ax.lines[0].get_ydata(), 100 * lc.width)
    ax = plot_asymmetry(model)
    np.testing.assert_allclose(ax.lines[0].get_ydata(), 100 * lc.asymmetry)
    assert lc.plot().lines
    assert plot_density(model).collections
    with pytest.raises(TypeError):
        plot_loop_width("not a model")
    fig = hysteresis_figure(PreisachModel.gaussian(n=20))
    assert len(fig.axes) >= 3


def test_save_readme_figure_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    from sim.hysteresis.plots import save_readme_figure

    path = save_readme_figure(str(tmp_path / "sub" / "loops.png"), PreisachModel.gaussian(n=20))
    with open(path, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
