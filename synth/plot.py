"""Pictures (matplotlib is an optional extra, imported lazily)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError, ArtifactError, MissingDependencyError

if TYPE_CHECKING:
    from synth.analysis.furuta_roa import BasinSlice, RegionOfAttraction


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (the ``plot`` extra)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - depends on the install
        raise MissingDependencyError("plotting needs matplotlib: pip install 'synth[plot]'") from None
    return plt


def save_figure(fig, path: str | Path, title: str = "") -> Path:
    """Title, tight layout, save at 120 dpi, close."""
    import matplotlib.pyplot as plt

    if title:
        fig.suptitle(title, fontsize=10)
    as_written(fig)
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    path = Path(path)
    try:
        write_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)
    return path


def as_written(fig) -> None:
    """Draw every text of ``fig`` as written, not as mathtext (before a layout measures them)."""
    from matplotlib.text import Text

    for text in fig.findobj(Text):
        text.set_parse_math(False)


def write_figure(fig, path: str | Path, **savefig) -> Path:
    """``fig`` rendered in the format its suffix names and written by
    :func:`synth.jsonfile.write_bytes` (atomic; through to a device).

    Every text is drawn as written: labels hold names from specs and artifacts, and a ``$`` in a
    member's name is a dollar sign, not the start of mathtext (which failed to parse).
    """
    import io

    from synth.jsonfile import write_bytes

    as_written(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".").lower() or "png", **savefig)
    return write_bytes(buf.getvalue(), path)


#: A plot of a run that settles shows its time axis up to :data:`SETTLE_MARGIN` times the time
#: from which every state stays within this fraction of its own peak deviation (the usual 2 %
#: settling band), so that a 30 s run does not squeeze a 3 s transient into the first tenth.
SETTLE_FRACTION = 0.02
SETTLE_MARGIN = 2.0


def axis_labels(model, plant=None) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(state labels, input labels)`` of a model: with the built-in plant's units
    (``"theta [rad]"``, ``"V_m [V]"``) when its names are the plant's, else the bare names."""
    if plant is not None and tuple(model.state_names) == tuple(type(plant).STATE_NAMES):
        return type(plant).labels()
    return tuple(model.state_names), tuple(model.input_names)


def settling_time(trajectories, fraction: float = SETTLE_FRACTION) -> float | None:
    """The time from which every state of every run stays within ``fraction`` of that state's
    peak deviation from ``x_eq``; ``None`` when a run is still outside at its last point."""
    t_s = 0.0
    for tr in trajectories:
        x_eq = 0.0 if tr.x_eq is None else np.asarray(tr.x_eq, float)
        d = np.abs(np.asarray(tr.x, float) - x_eq)
        if d.size == 0 or not np.isfinite(d).all():
            return None
        peak = d.max(axis=0)
        live = peak > 0
        outside = np.nonzero((d[:, live] > fraction * peak[live]).any(axis=1))[0]
        if outside.size == 0:
            continue
        if outside[-1] >= len(tr.t) - 1:
            return None
        t_s = max(t_s, float(tr.t[outside[-1] + 1]))
    return t_s


def _nice_ceil(v: float) -> float:
    """The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten that is at least ``v``."""
    e = 10.0 ** np.floor(np.log10(v))
    return float(next(m * e for m in (1, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10) if m * e >= v * (1 - 1e-12)))


def time_window(trajectories, fraction: float = SETTLE_FRACTION) -> tuple[float, float, str] | None:
    """``(t_show, t_settle, note)``: where a plot's time axis may end to show the transient, or
    ``None`` when the runs do not settle or already fill most of their horizon.

    ``t_show`` is :data:`SETTLE_MARGIN` times the settling time (:func:`settling_time`) rounded up
    to 1, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 times a power of ten; ``note`` says so, for the axis label.
    """
    trs = list(trajectories)
    if not trs:
        return None
    t_end = max(float(tr.t[-1]) for tr in trs)
    t_s = settling_time(trs, fraction)
    if t_s is None or t_s <= 0:
        return None
    show = _nice_ceil(SETTLE_MARGIN * t_s)
    if show >= 0.8 * t_end:
        return None
    note = (f"first {show:g} s of {t_end:.3g} s shown: every state within {100 * fraction:g} % of its peak "
            f"deviation from {t_s:.2g} s")
    return show, t_s, note


def _apply_window(axes, trajectories, window) -> str:
    """Set the time axis per ``window`` (``None``: the whole run, ``"settled"``:
    :func:`time_window`, or ``(t0, t1)``); the note for the x label, or ``""``."""
    if window is None:
        return ""
    if isinstance(window, str):
        if window != "settled":
            raise ArgumentError(f"expected None, 'settled' or (t0, t1), found {window!r}", argument="window")
        found = time_window(trajectories)
        if found is None:
            return ""
        axes[-1].set_xlim(0.0, found[0])
        return found[2]
    t0, t1 = (float(v) for v in window)
    axes[-1].set_xlim(t0, t1)
    return ""


def _autoscale_y(axes, t1: float | None) -> None:
    """Rescale each panel's y axis to the data left of ``t1`` (matplotlib scales to all of it)."""
    if t1 is None:
        return
    for ax in axes:
        lo, hi = np.inf, -np.inf
        for line in ax.get_lines():
            x, y = (np.asarray(v, float) for v in line.get_data())
            if x.size < 2 or line.get_gid() == "reference":
                continue
            keep = x <= t1
            if keep.any():
                yk = y[keep]
                yk = yk[np.isfinite(yk)]
                if yk.size:
                    lo, hi = min(lo, yk.min()), max(hi, yk.max())
        if np.isfinite(lo) and np.isfinite(hi):
            pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.06
            ax.set_ylim(lo - pad, hi + pad)


def mode_floor_time(tr, floor: float | None = None) -> float | None:
    """The first time ``|x - x_eq|`` falls under ``floor`` times its initial value (default
    :data:`synth.tolerances.MODE_FLOOR`): from there an argmin rule's mode is rounding noise.
    ``None`` if it never does."""
    floor = tolerances.MODE_FLOOR if floor is None else floor
    x_eq = 0.0 if tr.x_eq is None else tr.x_eq
    d = np.linalg.norm(np.asarray(tr.x, float) - x_eq, axis=1)
    if d.size < 2 or d[0] == 0:
        return None
    under = np.nonzero(d <= floor * d[0])[0]
    return float(tr.t[under[0]]) if under.size else None


def _mode_panel(ax, tr, modes: int, *, label: str = "mode (sigma)") -> None:
    """The switching signal up to where the state is numerically zero (:func:`mode_floor_time`)."""
    t_floor = mode_floor_time(tr)
    keep = np.ones(len(tr.t), bool) if t_floor is None else tr.t <= t_floor
    ax.step(tr.t[keep], tr.mode[keep] + 1, where="post", lw=0.8, color="k")
    ax.set_ylabel(label)
    ax.set_yticks(np.arange(1, modes + 1))
    ax.set_ylim(0.6, modes + 0.4)
    above = tr.switches_above()
    text = f"switching signal: {above} switches"
    if t_floor is not None:
        ax.axvline(t_floor, color="0.5", lw=0.8, ls=":")
        text += (f" while |x - x_eq| > {tolerances.MODE_FLOOR:g} |x0 - x_eq| (until {t_floor:.3g} s); "
                 f"the {tr.switches - above} after it are rounding, not drawn")
    ax.set_title(text, fontsize=8)


def plot_trajectory(tr, state_names, input_names, path: str | Path, *, title: str = "",
                    window: str | tuple[float, float] | None = None) -> Path:
    """States (one panel each), the input (held values as steps) and, if switched, the mode.

    Parameters
    ----------
    state_names, input_names : sequence of str
        Axis labels, with units where known (:func:`axis_labels`).
    window : None, "settled" or (t0, t1)
        The time axis: the whole run, the transient (:func:`time_window`, said in the x label), or
        the given interval.
    """
    plt = pyplot()
    n = tr.x.shape[1]
    switched = tr.mode.size and tr.mode.max() > 0
    rows = n + 1 + (1 if switched else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(7.5, 1.6 * rows + 0.6), sharex=True)
    for i in range(n):
        axes[i].plot(tr.t, tr.x[:, i], lw=1.2)
        axes[i].set_ylabel(state_names[i] if i < len(state_names) else f"x{i + 1}")
        axes[i].grid(alpha=0.3)
    for j in range(tr.u.shape[1]):
        axes[n].step(tr.t, tr.u[:, j], where="post", lw=1.0,
                     label=input_names[j] if j < len(input_names) else f"u{j + 1}")
    axes[n].set_ylabel(", ".join(input_names) if input_names else "input")
    axes[n].grid(alpha=0.3)
    if switched:
        _mode_panel(axes[n + 1], tr, int(tr.mode.max()) + 1)
    note = _apply_window(axes, [tr], window)
    if note:
        _autoscale_y(axes[:n + 1], axes[-1].get_xlim()[1])
    axes[-1].set_xlabel("t [s]" + (f"   ({note})" if note else ""))
    return save_figure(fig, path, title)


def plot_cost_grid(art: dict, path: str | Path) -> Path:
    """Guaranteed cost over the (p, q) Metzler grid with the best single-mode cost (seed 002 Figure 8).

    Left: a heat map with the contour where the switched guarantee equals the best
    single-mode H2 cost (the plane of Figure 8), infeasible points hatched, the optimum
    marked. Right: the same as a 3-D surface with the plane.
    """
    plt = pyplot()
    grid = art.get("grid") or {}
    if "p" not in grid or "q" not in grid:
        raise ArtifactError("the artifact has no (p, q) grid (only two-mode lm-h2 designs have one)", key="grid")
    p = np.asarray(grid["p"], float)
    q = np.asarray(grid["q"], float)
    C = np.array([[np.nan if v is None else v for v in row] for row in grid["cost"]], float)
    singles = [c for c in art["costs"].get("per_mode") or [] if c is not None]
    # a network has no single-mode cost (no member can be served for ever): its plane is the round robin
    ref_label = "best single mode"
    if singles:
        best_single = min(singles)
    elif art["costs"].get("round_robin") is not None:
        best_single, ref_label = art["costs"]["round_robin"], "round robin"
    else:
        best_single = float(np.nanmax(C)) if np.isfinite(C).any() else 0.0
    from matplotlib.colors import LogNorm

    fig = plt.figure(figsize=(11, 4.6))
    ax = fig.add_subplot(1, 2, 1)
    Pm, Qm = np.meshgrid(p, q, indexing="ij")
    finite = C[np.isfinite(C)]
    # a few points far above the rest (a pair network: 5.8 next to 0.255) would flatten a linear scale
    norm = LogNorm(finite.min(), finite.max()) if finite.size and finite.min() > 0 and \
        finite.max() > 10 * finite.min() else None
    # p on x and q on y, as the surface on the right
    mesh = ax.pcolormesh(Pm, Qm, C, shading="nearest", cmap="viridis", norm=norm)
    # plain tick labels (the figures are drawn without mathtext: names may hold '$')
    from matplotlib.ticker import FormatStrFormatter

    cb = fig.colorbar(mesh, ax=ax, label="guaranteed H2 cost" + (" (log scale)" if norm is not None else ""),
                      format="%.3g")
    cb.ax.yaxis.set_minor_formatter(FormatStrFormatter("%.3g"))
    if best_single is not None and np.isfinite(C).sum() > 3 and np.nanmin(C) < best_single < np.nanmax(C):
        cs = ax.contour(Pm, Qm, np.where(np.isfinite(C), C, np.nanmax(C)), levels=[best_single], colors="w",
                        linewidths=1.5)
        ax.clabel(cs, fmt={best_single: f"{ref_label} {best_single:.4g}"}, fontsize=8)
    bad = ~np.isfinite(C)
    if bad.any():
        ax.scatter(Pm[bad], Qm[bad], marker="x", color="r", s=20, label="infeasible")
    b = grid.get("best") or {}
    if "p" in b:
        ax.plot(b["p"], b["q"], "w*", ms=14, mec="k", label="optimum")
    if bad.any() or "p" in b:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=8, frameon=False)
    discrete = art.get("sampling_period") is not None or (art.get("model") or {}).get("discrete")
    px, qx = (("p = pi_11 (stay in mode 1)", "q = pi_22 (stay in mode 2)") if discrete else
              ("p = pi_21 (rate from mode 1 to 2)", "q = pi_12 (rate from mode 2 to 1)"))
    ax.set_xlabel(px)
    ax.set_ylabel(qx)
    ax.set_title(f"guaranteed cost, min {art['costs']['guaranteed']:.4g} at (p, q) = ({b.get('p')}, {b.get('q')})",
                 fontsize=9)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    ax3.plot_surface(Pm, Qm, np.ma.masked_invalid(C), cmap="viridis", alpha=0.9, linewidth=0)
    if best_single is not None:
        ax3.plot_surface(Pm, Qm, np.full_like(C, best_single), color="gray", alpha=0.35, linewidth=0)
    ax3.set_xlabel(px.split(" (")[0])
    ax3.set_ylabel(qx.split(" (")[0])
    ax3.set_zlabel("cost", labelpad=4)
    ax3.set_box_aspect(None, zoom=0.85)  # room for the z label inside the figure
    ax3.set_title(f"switched guarantee vs {ref_label} (plane)", fontsize=9)
    return save_figure(fig, path, f"{art['name']}: Lyapunov-Metzler grid")


def plot_switched_vs_single(trajectories: dict, state_names, path: str | Path, *, title: str = "",
                            input_names=(), window: str | tuple[float, float] | None = None) -> Path:
    """State, input and switching signal of the switched design against single-mode designs (Figure 9).

    Parameters
    ----------
    trajectories : dict
        Label to :class:`synth.simulate.Trajectory`; the first is the switched design.
    state_names, input_names : sequence of str
        Axis labels, with units where known (:func:`axis_labels`).
    window : None, "settled" or (t0, t1)
        As for :func:`plot_trajectory`.
    """
    plt = pyplot()
    first = next(iter(trajectories.values()))
    n = first.x.shape[1]
    rows = n + 2
    fig, axes = plt.subplots(rows, 1, figsize=(7.5, 1.45 * rows + 0.8), sharex=True)
    for k, (label, tr) in enumerate(trajectories.items()):
        style = {"lw": 1.6 if k == 0 else 1.0, "ls": "-" if k == 0 else "--"}
        for i in range(n):
            axes[i].plot(tr.t, tr.x[:, i], label=f"{label} (cost {tr.cost:.4g})" if i == 0 else None, **style)
        if tr.u.shape[1]:  # a plant switched by its rule alone has no input
            axes[n].step(tr.t, tr.u[:, 0], where="post", **style)
    for i in range(n):
        axes[i].set_ylabel(state_names[i] if i < len(state_names) else f"x{i + 1}")
        axes[i].grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right")
    axes[n].set_ylabel(", ".join(input_names) if len(input_names) else "input")
    axes[n].grid(alpha=0.3)
    _mode_panel(axes[n + 1], first, int(first.mode.max()) + 1)
    note = _apply_window(axes, list(trajectories.values()), window)
    if note:
        _autoscale_y(axes[:n + 1], axes[-1].get_xlim()[1])
    axes[-1].set_xlabel("t [s]" + (f"   ({note})" if note else ""))
    return save_figure(fig, path, title)


def plot_network(tr, rb, path: str | Path, *, title: str = "",
                 window: str | tuple[float, float] | None = None) -> Path:
    """Several plants on one channel: each member's states and its (held) input, and the schedule.

    Parameters
    ----------
    tr : synth.simulate.Trajectory
        The members side by side (``synth.checks.network.simulate_network``); ``tr.mode`` is the
        member served at each sample.
    rb : synth.checks.network.NetworkRebuilt
        For the members' names, state names (with units where built in) and blocks.
    window : None, "settled" or (t0, t1)
        As for :func:`plot_trajectory`.
    """
    plt = pyplot()
    members = rb.members
    net = rb.network
    rows = 2 * len(members) + 1
    fig, axes = plt.subplots(rows, 1, figsize=(7.5, 1.35 * rows + 0.8), sharex=True,
                             gridspec_kw={"height_ratios": [2, 1] * len(members) + [1]})
    for m, mb in enumerate(members):
        a, b = net.states[m]
        ax = axes[2 * m]
        names, inputs = axis_labels(mb.model, mb.plant)
        names = names or tuple(f"x{k + 1}" for k in range(b - a))
        # the states of one member have different units (m, rad, m/s, rad/s): each is drawn divided by
        # its own peak deviation, which the legend gives with its unit, so every state is visible
        for k in range(b - a):
            dev = np.asarray(tr.x[:, a + k] - rb.x_eq[a + k], float)
            peak = float(np.nanmax(np.abs(dev))) if dev.size else 0.0
            name, _, unit = names[k].partition(" [")
            unit = f" {unit[:-1]}" if unit.endswith("]") else ""
            ax.plot(tr.t, dev / peak if peak > 0 else dev, lw=1.1, label=f"{name} (peak {peak:.3g}{unit})")
        ax.set_ylabel(f"{mb.name}\nstate / its peak", fontsize=8)
        ax.set_ylim(-1.1, 1.1)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=min(2, b - a))
        ua = m * net.q
        for j in range(net.q):
            axes[2 * m + 1].step(tr.t, tr.u[:, ua + j], where="post", lw=1.0, color=f"C{m}")
        axes[2 * m + 1].set_ylabel(f"{mb.name}\n{', '.join(inputs) or 'input'} (held)", fontsize=8)
        axes[2 * m + 1].grid(alpha=0.3)
    ax = axes[-1]
    # the schedule up to where the state is numerically zero (afterwards the argmin is rounding)
    t_floor = mode_floor_time(tr)
    keep = np.ones(len(tr.t), bool) if t_floor is None else tr.t <= t_floor
    ax.step(tr.t[keep], tr.mode[keep] + 1, where="post", color="k", lw=0.8)
    if t_floor is not None:
        ax.axvline(t_floor, color="0.5", lw=0.8, ls=":")
    ax.set_yticks(np.arange(1, len(members) + 1), [mb.name for mb in members], fontsize=7)
    # who was served at each sample (the recorded points include points inside the periods)
    T = net.period
    k, first = np.unique(np.round(np.asarray(tr.t) / T), return_index=True)
    first = first[k * T < tr.t[-1] - 1e-9 * T]
    served = np.bincount(np.asarray(tr.mode[first], int), minlength=len(members)) if first.size else []
    ax.set_title(f"channel over {sum(served)} samples: " + ", ".join(f"{mb.name} {100 * c / max(1, sum(served)):.1f} %"
                                                                  for mb, c in zip(members, served)), fontsize=8)
    ax.set_ylabel("served", fontsize=8)
    note = _apply_window(axes, [tr], window)
    if note:
        _autoscale_y(axes[:-1], axes[-1].get_xlim()[1])
    axes[-1].set_xlabel("t [s]" + (f"   ({note})" if note else ""))
    return save_figure(fig, path, title)


@dataclass(frozen=True)
class Panel:
    """One panel of :func:`plot_runs`: a signal of every run against time.

    Attributes
    ----------
    ylabel : str
    signal : tuple of (str, int)
        ``("x", i)`` for state ``i``, ``("u", j)`` for input ``j`` of each trajectory.
    scale : float
        Multiplies the signal (e.g. ``180 / pi`` to draw an angle in degrees).
    refs : tuple of (float, str)
        Horizontal reference lines (already scaled) with their legend labels, e.g. a seed's
        printed value.
    ylim : tuple of float, optional
        Vertical limits (the runs may leave them, e.g. a pendulum that falls).
    """

    ylabel: str
    signal: tuple[str, int]
    scale: float = 1.0
    refs: tuple[tuple[float, str], ...] = ()
    ylim: tuple[float, float] | None = None


def plot_runs(runs: Mapping[str, object], panels: Sequence[Panel], path: str | Path, *, title: str = "",
              xlim: tuple[float, float] | None = None, held: bool = True, legend_loc: str = "best") -> Path:
    """Several closed-loop runs overlaid, one panel per selected signal.

    Parameters
    ----------
    runs : mapping
        Legend label to :class:`synth.simulate.Trajectory` (drawn in order; the first solid
        and thicker, inputs as held steps).
    panels : sequence of Panel
    xlim : tuple of float, optional
        Time window [s].
    held : bool
        Draw inputs as held steps (a sampled controller); ``False`` for a continuous one.
    legend_loc : str
        Where the legends go (a matplotlib location).
    """
    plt = pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(7.5, 1.9 * len(panels) + 0.9), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, pnl in zip(axes, panels):
        kind, idx = pnl.signal
        for k, (label, tr) in enumerate(runs.items()):
            y = (tr.x[:, idx] if kind == "x" else tr.u[:, idx]) * pnl.scale
            style = {"lw": 1.5 if k == 0 else 1.1, "ls": "-" if k < 3 else "--", "label": label, "color": f"C{k}"}
            if kind == "u" and held:
                ax.step(tr.t, y, where="post", **style)
            else:
                ax.plot(tr.t, y, **style)
        for j, (v, text) in enumerate(pnl.refs):
            ax.axhline(v, color="0.35", lw=0.9, ls=(0, (4, 2)) if j % 2 == 0 else ":", label=text)
        if pnl.ylim is not None:
            ax.set_ylim(*pnl.ylim)
        ax.set_ylabel(pnl.ylabel)
        ax.grid(alpha=0.3)
        # the first panel names the runs (and its references); the others only their references
        shown = [(h, lab) for h, lab in zip(*ax.get_legend_handles_labels()) if ax is axes[0] or lab not in runs]
        if shown:
            ax.legend(*zip(*shown), fontsize=7, loc=legend_loc)
    if xlim is not None:
        axes[-1].set_xlim(*xlim)
    axes[-1].set_xlabel("t [s]")
    return save_figure(fig, path, title)


def plot_basins(
    sweeps: Sequence[RegionOfAttraction],
    slices: Sequence[BasinSlice] = (),
    *,
    path: str | os.PathLike[str] | None = None,
    reference_deg: float | None = 30.0,
):
    """Plot the 1-D sweeps (top) and the 2-D slices side by side (bottom).

    Parameters
    ----------
    sweeps : sequence of RegionOfAttraction
    slices : sequence of BasinSlice
    path : path, optional
        Save the figure there (PNG/PDF by extension).
    reference_deg : float or None
        Draw the seed's reported region (30 degrees, section 5.2.1) for comparison.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = pyplot()

    ncol = max(1, len(slices))
    names = [f"{r.label} ({r.theta_u_deg:g} deg)" for r in sweeps]
    # wide enough for the sweeps' labels beside the axis; constrained layout keeps every label,
    # title and tick inside the figure (tight_layout cut the x label of one narrow column)
    width = max(5.0 * ncol, 4.5 + 0.075 * max((len(t) for t in names), default=0))
    fig = plt.figure(figsize=(width, 7.0 if slices else 3.0), layout="constrained")
    grid = fig.add_gridspec(2 if slices else 1, ncol, height_ratios=[1, 1.4] if slices else None)
    ax = fig.add_subplot(grid[0, :])
    for k, r in enumerate(sweeps):
        ok = np.array([o == "converged" for o in r.outcomes])
        ax.scatter(r.grid_deg[ok], np.full(ok.sum(), k), marker="o", color="tab:green",
                   label="converged" if k == 0 else None)
        ax.scatter(r.grid_deg[~ok], np.full((~ok).sum(), k), marker="x", color="tab:red",
                   label="did not converge" if k == 0 else None)
        ax.plot([-r.theta_u_deg, r.theta_u_deg], [k + 0.2] * 2, color="k")
    if reference_deg is not None:
        for s in (-1, 1):
            ax.axvline(s * reference_deg, ls="--", color="gray", label=f"{reference_deg:g} deg" if s == 1 else None)
    ax.set_ylim(-0.6, len(sweeps) - 0.4)
    ax.set_yticks(range(len(sweeps)), names)
    ax.set_xlabel("theta_u(0) [deg], from rest (bar: the region found)")
    ax.legend(fontsize=7, loc="upper right", ncol=3)
    for k, s in enumerate(slices):
        a2 = fig.add_subplot(grid[1, k])
        a2.pcolormesh(s.theta_u_deg, s.dtheta_u, s.converged.astype(float), cmap="RdYlGn", vmin=0, vmax=1,
                      shading="nearest")
        a2.set_title(f"{s.label}: {100 * s.fraction:.0f}% converge", fontsize=9)
        a2.set_xlabel("theta_u(0) [deg]")
        a2.set_ylabel("theta_u'(0) [rad/s]")
        from matplotlib.patches import Patch

        cmap = plt.get_cmap("RdYlGn")
        a2.legend(handles=[Patch(color=cmap(1.0), label="converges"), Patch(color=cmap(0.0), label="does not")],
                  fontsize=7, loc="upper right")
    as_written(fig)
    if path is not None:
        write_figure(fig, path)
    return fig
