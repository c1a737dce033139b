"""Every figure the tools draw, in the paper's style (matplotlib, no display needed): a planned move
(``flexmove plan``), a recorded move (the session report), calibration's fits, the estimate of the
object's state beside the rig's truth."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def plot_profile(path, t, translational, relative, title: str = "") -> None:
    """Fig. 1 (``translational``: s, v, u) over Fig. 2 (``relative``: x_r, v_r, a_r) of the paper, one PNG."""
    (s, v, u), (x_r, v_r, a_r) = translational, relative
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


def plot_move(path, r) -> None:
    """One move of a session report (``report.MoveReport``): the paper's Figs. 1, 2, 4 and 5, its
    evaluation window shaded."""
    c = r.curves
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    ax = axes[0, 0]
    for key, label in (("s", "s_e [m]"), ("v", "v_e [m/s]"), ("u", "u_e [m/s²]")):
        ax.plot(c["t"], c[key], label=label)
    ax.set_title(f"Fig. 1 — translational motion ({r.profile} {r.periods})".strip())
    ax = axes[0, 1]
    ax.plot(c["t_rel"], 1e3 * c["x_r"], label="x_r [mm]")
    ax.plot(c["t_rel"], c["v_r"], label="v_r [m/s]")
    ax.plot(c["t_rel"], c["a_r"], label="a_r [m/s²]")
    ax.set_title("Fig. 2 — relative motion (model, identified k and ζ)")
    ax = axes[1, 0]
    ax.plot(c["t_acc"], c["acc"], lw=0.6, label="tip acceleration [m/s²]")
    ax.set_title("Fig. 4 — tip oscillation, unfiltered")
    ax = axes[1, 1]
    ax.plot(c["t_acc"], c["acc_zero_phase"], label="tip acceleration [m/s²]")
    ax.set_title("Fig. 5 — zero-phase Butterworth, 4th order, 20 Hz")
    for ax in axes.ravel():
        ax.axvspan(*c["window"], color="0.9", zorder=0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        ax.set_xlabel("t from the move's start [s]")
    fig.suptitle(
        f"{r.move.name}: duration {r.duration_s:.3f} s, residual ±{r.amplitude_mm:.3f} mm (shaded: evaluation window)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_fits(path, windows) -> None:
    """Calibration's windows ``(t_ns after the move, filtered acceleration, Identification)``, each with
    its fitted damped sinusoid."""
    n = max(1, len(windows))
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.2 * n), squeeze=False)
    for ax, (t_ns, a, fit) in zip(axes[:, 0], windows):
        t = t_ns * 1e-9
        ax.plot(t, a, lw=0.8, label="filtered tip acceleration")
        if fit.valid:
            s = fit.damping_ratio * fit.natural_frequency
            wd = fit.natural_frequency * math.sqrt(max(0.0, 1 - fit.damping_ratio**2))
            basis = np.column_stack([np.exp(-s * t) * np.cos(wd * t), np.exp(-s * t) * np.sin(wd * t), np.ones_like(t)])
            coef, *_ = np.linalg.lstsq(basis, a, rcond=None)
            ax.plot(
                t,
                basis @ coef,
                "--",
                label=f"fit: k = {fit.natural_frequency:.5g} rad/s, ζ = {fit.damping_ratio:.4g}, R² = {fit.r2:.4f}",
            )
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("t after the move [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_object_state(png, series) -> None:
    """The rig's truth and the monitor's estimate of the tip relative to the platform over time:
    ``series`` ``{"truth" | "estimate": [(stamp_ns, x m, std m), ...]}``, the estimate with 3 std."""
    t0 = min(v[0][0] for v in series.values())
    fig, ax = plt.subplots(figsize=(10, 4))
    for key, label, style in (("truth", "rig (truth)", "k-"), ("estimate", "monitor's estimate", "C1--")):
        if series.get(key):
            t, x, std = (np.array(c) for c in zip(*series[key]))
            ax.plot((t - t0) * 1e-9, x * 1e3, style, lw=1, label=label)
            if key == "estimate":
                ax.fill_between((t - t0) * 1e-9, (x - 3 * std) * 1e3, (x + 3 * std) * 1e3, color="C1", alpha=0.2)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tip relative to the platform (mm)")
    ax.legend()
    ax.grid(alpha=0.3)
    Path(png).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110, bbox_inches="tight")
    plt.close(fig)
