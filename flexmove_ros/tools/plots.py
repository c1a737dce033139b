"""Figures in the paper's style (matplotlib, no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def plot_profile(path, t, s, v, u, x_r, v_r, a_r, title: str = "") -> None:
    """Fig. 1 (translational s, v, u) over Fig. 2 (relative x_r, v_r, a_r) of the paper, one PNG."""
    rows = (
        ("Translational motion", ((s, "s_e [m]"), (v, "v_e [m/s]"), (u, "u_e [m/s²]"))),
        ("Relative motion", ((x_r * 1e3, "x_r [mm]"), (v_r, "v_r [m/s]"), (a_r, "a_r [m/s²]"))),
    )
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    for r, (name, curves) in enumerate(rows):
        for c, (y, label) in enumerate(curves):
            ax = axes[r, c]
            ax.plot(t, y, color=f"C{c}")
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
            if c == 1:
                ax.set_title(name)
            if r == 1:
                ax.set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
