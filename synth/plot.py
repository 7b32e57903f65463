"""Pictures (matplotlib is an optional extra, imported lazily)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synth.errors import SpecError


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - depends on the install
        raise SpecError("plotting needs matplotlib: pip install 'synth[plot]'", key="--plot") from None
    return plt


def plot_trajectory(tr, state_names, input_names, path: str | Path, *, title: str = "") -> Path:
    """States (one panel each), the input (held values as steps) and, if switched, the mode."""
    plt = _pyplot()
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
    axes[n].set_ylabel("input")
    axes[n].grid(alpha=0.3)
    if switched:
        axes[n + 1].step(tr.t, tr.mode + 1, where="post", lw=1.0, color="k")
        axes[n + 1].set_ylabel("mode")
        axes[n + 1].set_yticks(np.arange(1, tr.mode.max() + 2))
    axes[-1].set_xlabel("t [s]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
