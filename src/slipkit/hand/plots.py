"""Plots of the hand evaluation (paper 001): sensor traces, ROC curves, slip per object."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_sensor_traces", "plot_roc", "plot_slip_per_object"]


def plot_sensor_traces(trials: list[dict], path: str | Path, dt: float = 0.004) -> Path:
    """One panel per trial: proximal pressures of both grasping fingers, the detector's
    alarms (red ticks), the true slip (grey band) and the slip distance."""
    n = len(trials)
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.4 * n), squeeze=False, sharex=True)
    for ax, trial in zip(axes[:, 0], trials, strict=True):
        tr = trial["trace"]
        t = np.arange(len(tr["label"])) * dt
        p = np.asarray(tr["pressure"], float)
        for k, style in ((0, "-"), (2, "--")):
            for i in range(5):
                ax.plot(t, p[:, k, i], style, lw=0.8, color=plt.cm.viridis(i / 4))
        top = max(5.0, float(p[:, [0, 2], :5].max()) * 1.1)
        ax.fill_between(
            t, 0, top, where=tr["label"] > 0.5, color="0.8", step="mid", label="true slip"
        )
        alarms = t[np.asarray(tr["det"]) > 0.5]
        ax.plot(alarms, np.full(alarms.shape, top * 0.97), "|", color="red", ms=8, label="detected")
        ax.set_ylim(0, top)
        ax.set_ylabel("counts")
        ax2 = ax.twinx()
        ax2.plot(t, tr["slip_mm"], color="black", lw=1.2, label="slip (mm)")
        ax2.set_ylabel("slip mm")
        ax.set_title(
            f"{trial['method']}: {trial['object_name']}, roll {trial['roll']:g} deg, "
            f"{trial['disturbance']} - {'held' if trial['held'] else 'lost'}",
            fontsize=9,
        )
    axes[0, 0].legend(loc="upper left", fontsize=7)
    axes[-1, 0].set_xlabel("time from release (s); solid: finger 0, dashed: finger 2")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


def plot_roc(roc: dict[str, dict], path: str | Path) -> Path:
    fig, ax = plt.subplots(figsize=(5, 5))
    for name, r in roc.items():
        ax.plot(r["fpr"], r["tpr"], label=f"{name} (AUC {r['auc']:.3f})")
    ax.plot([0, 1], [0, 1], ":", color="0.5")
    ax.set_xscale("symlog", linthresh=1e-3)
    ax.set_xlim(0, 1)
    ax.set_xlabel("false-positive rate (quiet samples)")
    ax.set_ylabel("true-positive rate (slip samples)")
    ax.set_title("Slip detectors on held-out recordings")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


def plot_slip_per_object(rows: list[dict], path: str | Path) -> Path:
    """Slip distance (mm) per object and method (closed-loop trials)."""
    objects = sorted({r["object_name"] for r in rows})
    methods = sorted({r["method"] for r in rows})
    fig, ax = plt.subplots(figsize=(10, 4))
    width = 0.8 / max(1, len(methods))
    for j, m in enumerate(methods):
        data = [
            [r["max_slip_mm"] for r in rows if r["object_name"] == o and r["method"] == m]
            for o in objects
        ]
        pos = np.arange(len(objects)) + (j - (len(methods) - 1) / 2) * width
        bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True, showfliers=True)
        for patch in bp["boxes"]:
            patch.set_facecolor(plt.cm.tab10(j))
        ax.plot([], [], color=plt.cm.tab10(j), lw=6, label=m)
    ax.set_xticks(np.arange(len(objects)), objects)
    ax.set_ylabel("slip distance (mm); 25 = lost")
    ax.legend(fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)
