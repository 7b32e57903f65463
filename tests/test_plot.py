"""The pictures the command line draws: units on the axes, a time axis that shows the transient,
a switching panel that stops where the state is numerically zero, a basin plot whose labels fit,
and one picture that cannot be drawn not blocking the others (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from synth.cli import main  # noqa: E402
from synth.plants import CartPole, Furuta  # noqa: E402
from synth.plot import _nice_ceil, axis_labels, mode_floor_time, settling_time, time_window  # noqa: E402
from synth.simulate import Trajectory  # noqa: E402


def _run(t, x, mode=None) -> Trajectory:
    x = np.asarray(x, float).reshape(len(t), -1)
    mode = np.zeros(len(t), int) if mode is None else np.asarray(mode, int)
    switches = int(np.count_nonzero(np.diff(mode)))
    return Trajectory(t=np.asarray(t, float), x=x, u=np.zeros((len(t), 1)), mode=mode, cost=1.0,
                      sampled_cost=None, switches=switches, status="converged", t_end=float(t[-1]),
                      x_eq=np.zeros(x.shape[1]))


def test_built_in_plants_label_their_axes_with_units():
    states, inputs = CartPole.labels()
    assert states == ("x_c [m]", "theta [rad]", "dx_c [m/s]", "dtheta [rad/s]") and inputs == ("V_m [V]",)
    plant = Furuta.from_params()
    assert axis_labels(plant.linearize(), plant) == (("theta_a [rad]", "dtheta_a [rad/s]", "theta_u [rad]",
                                                      "dtheta_u [rad/s]"), ("v_a [V]",))
    # a linear plant (no built-in model) keeps its bare names
    assert axis_labels(plant.linearize(), None) == (Furuta.STATE_NAMES, Furuta.INPUT_NAMES)


def test_the_time_axis_ends_where_the_transient_has_settled():
    t = np.linspace(0.0, 30.0, 30001)
    tr = _run(t, np.exp(-t))
    # exp(-t) <= 2 % of its peak from t = ln 50 = 3.912 s (to the 1 ms grid)
    assert settling_time([tr]) == pytest.approx(np.log(50.0), abs=1e-3)
    show, t_s, note = time_window([tr])
    assert show == 8.0 and t_s == pytest.approx(np.log(50.0), abs=1e-3)
    assert note == "first 8 s of 30 s shown: every state within 2 % of its peak deviation from 3.9 s"
    # the slower of two runs sets the window
    assert time_window([tr, _run(t, np.exp(-t / 2))])[0] == 20.0
    assert [_nice_ceil(v) for v in (0.7, 5.35, 7.82, 11.0, 26.0)] == [0.8, 6.0, 8.0, 15.0, 30.0]


def test_no_window_when_the_run_does_not_settle_or_fills_its_horizon():
    t = np.linspace(0.0, 10.0, 1001)
    assert time_window([_run(t, np.cos(t))]) is None  # still oscillating at the end
    assert settling_time([_run(t, np.cos(t))]) is None
    assert time_window([_run(t, np.exp(-t / 3))]) is None  # settles at 11.7 s: beyond the run


def test_the_switching_panel_stops_where_the_state_is_numerically_zero():
    t = np.linspace(0.0, 30.0, 3001)
    x = np.exp(-t)  # under 1e-9 of x0 from ln 1e9 = 20.72 s
    mode = (np.arange(t.size) // 7) % 2
    tr = _run(t, x, mode)
    assert mode_floor_time(tr) == pytest.approx(20.73, abs=0.01)
    assert tr.switches_above() < tr.switches


LINEAR3 = ('[plant]\nmodel = "linear"\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0]]\n'
           '[sampling]\nperiod = 0.2\n[design]\nmethod = "lm-h2"\nx0 = [1.0, 0.5]\n'
           + '[[design.outputs]]\nE = [[1.0, 0.0], [0.0, 0.0]]\nF = [[0.0], [1.0]]\n' * 2
           + '[[design.outputs]]\nE = [[0.0, 1.0], [0.0, 0.0]]\nF = [[0.0], [0.5]]\n'
           + "[design.grid]\nstep = 1.0\n")


def test_a_grid_that_cannot_be_drawn_does_not_block_the_trajectories(write_spec, tmp_path, capsys):
    spec = write_spec(LINEAR3)
    art = tmp_path / "three.json"
    assert main(["solve", str(spec), "--out", str(art), "-q"]) == 0
    grid, traj = tmp_path / "g.png", tmp_path / "t.png"
    assert main(["plot", str(art), "--grid", str(grid), "--trajectories", str(traj)]) == 2
    out, err = capsys.readouterr()
    assert "--grid:" in err and "no (p, q) grid" in err and "not drawn" in err
    assert not grid.exists() and traj.stat().st_size > 10_000
    assert "trajectory plot written to" in out


def test_the_basin_figure_keeps_its_labels_inside(tmp_path):
    """One narrow column cut its x label and the slice's title (tight_layout): every text of the
    figure now lies inside it."""
    import matplotlib.pyplot as plt

    from synth.analysis.furuta_roa import BasinSlice, RegionOfAttraction
    from synth.plot import plot_basins

    grid = np.arange(-44.0, 45.0, 4.0)
    roa = RegionOfAttraction("furuta-lqr-appendix-c", grid,
                             tuple("converged" if abs(g) <= 39 else "fell" for g in grid), 39.0, 39.0, 39.0, 0, {})
    th, dth = np.linspace(-45, 45, 10), np.linspace(-8, 8, 9)
    sl = BasinSlice("furuta-lqr-appendix-c", th, dth,
                    np.where(np.add.outer(dth / 8, th / 45) < 0.5, "converged", "fell"), {})
    fig = plot_basins([roa], [sl], path=tmp_path / "b.png")
    fig.canvas.draw()
    box = fig.bbox
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        for text in (ax.xaxis.label, ax.yaxis.label, ax.title):
            if text.get_text():
                e = text.get_window_extent(renderer)
                assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1, text.get_text()
    # the slice says which colour converges (its title said "(green)")
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert labels == ["converges", "does not"]
    plt.close(fig)


def test_help_says_which_artifacts_plot_takes(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "plot draw an lm-h2 artifact (cost grid, trajectories) or, with --basin, any artifact's regions" in text
    with pytest.raises(SystemExit):
        main(["plot", "--help"])
    assert "one picture could not be drawn" in capsys.readouterr().out


def test_models_lists_states_with_units(capsys):
    assert main(["models"]) == 0
    assert "states: x_c [m], theta [rad], dx_c [m/s], dtheta [rad/s]; input: V_m [V]" in capsys.readouterr().out


def test_the_cost_grid_puts_p_on_x_in_both_panels_and_spreads_a_wide_range_on_a_log_scale(tmp_path, monkeypatch):
    """Newcomer pass: the heat map had q on x and p on y while the surface had p on x; p and q were not
    explained; the pair network's 5.8 next to 0.255 made a linear colour scale one colour."""
    import json

    from conftest import PLANTS_DIR

    import synth.plot as plot

    out = tmp_path / "pair.json"
    assert main(["solve", str(PLANTS_DIR / "ip02-pair-network.toml"), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    seen = {}
    monkeypatch.setattr(plot, "save_figure", lambda fig, path, title="": seen.setdefault("fig", fig))
    plot.plot_cost_grid(art, tmp_path / "g.png")
    heat, _, surface = seen["fig"].axes[:3]
    assert heat.get_xlabel().startswith("p = pi_11") and heat.get_ylabel().startswith("q = pi_22")
    assert surface.get_xlabel() == "p = pi_11" and surface.get_ylabel() == "q = pi_22"
    mesh = heat.collections[0]
    assert type(mesh.norm).__name__ == "LogNorm"
    assert all("$" not in t.get_text() for t in seen["fig"].axes[1].get_yticklabels(minor=True))
