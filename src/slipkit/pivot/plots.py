"""Plots written next to the numbers (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_slip_trace", "plot_taxel_images"]


def plot_taxel_images(ax_row, taxels_kpa: np.ndarray, vmax: float, title: str) -> None:
    """Draw the two pads' images (rows along the finger, columns across) into two axes."""
    for ax, img, side in zip(ax_row, taxels_kpa, ("left", "right"), strict=True):
        ax.imshow(img.T, cmap="inferno", vmin=0.0, vmax=vmax, origin="upper", aspect="equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{title}\n{side}", fontsize=7)


def plot_slip_trace(trace, path: str | Path, title: str = "scripted slip") -> Path:
    """Angle trace (true, accelerometer, touch estimate), grip force, dynamic channels,
    and the tactile images at a few moments, into one PNG."""
    path = Path(path)
    t = trace.time_s
    moments = [
        trace.open_time_s - 0.05,
        trace.open_time_s + 0.3 * (trace.close_time_s - trace.open_time_s),
        trace.close_time_s,
        t[-1],
    ]
    idx = [int(np.clip(np.searchsorted(t, m), 0, len(t) - 1)) for m in moments]
    fig = plt.figure(figsize=(11, 8))
    gs = fig.add_gridspec(4, 8, height_ratios=[2.2, 1, 1, 1.2])
    ax = fig.add_subplot(gs[0, :])
    ax.plot(t, trace.angle_deg, label="true angle", lw=2)
    ax.plot(t, trace.accel_angle_deg, label="accelerometer (label)", lw=1, alpha=0.8)
    ax.plot(t, trace.tactile_angle_deg, label="from touch (4x7 images)", lw=1, ls="--")
    for x, lab in ((trace.open_time_s, "open"), (trace.close_time_s, "re-close")):
        if np.isfinite(x):
            ax.axvline(x, color="k", ls=":", lw=1)
            ax.text(x, ax.get_ylim()[1], f" {lab}", va="top", fontsize=8)
    ax.set_ylabel("object angle (deg)")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="lower right")
    ax2 = fig.add_subplot(gs[1, :], sharex=ax)
    ax2.plot(t, trace.grip_force_n, color="tab:red")
    ax2.set_ylabel("grip force (N)")
    ax3 = fig.add_subplot(gs[2, :], sharex=ax)
    ax3.plot(t, trace.dynamic[:, 0], label="left")
    ax3.plot(t, trace.dynamic[:, 1], label="right")
    ax3.set_ylabel("dynamic (a.u.)")
    ax3.set_xlabel("time (s)")
    ax3.legend(fontsize=8)
    vmax = max(float(trace.taxels_kpa[idx].max()), 1.0)
    for k, i in enumerate(idx):
        axes = [fig.add_subplot(gs[3, 2 * k]), fig.add_subplot(gs[3, 2 * k + 1])]
        plot_taxel_images(
            axes, trace.taxels_kpa[i], vmax, f"t={t[i]:.2f}s {trace.angle_deg[i]:.0f} deg"
        )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
