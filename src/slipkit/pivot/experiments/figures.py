"""The pivot evaluation's figures, from trial records: histograms, error per target and
angle traces of the first object set at the fixed targets, and for each unseen-object
condition the final error against the target, per object family.

matplotlib is imported when the figures are drawn (it is slow to import).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from slipkit.pivot.control.catalog import CONTROLLER_NAMES
from slipkit.pivot.experiments.summary import object_family

__all__ = ["evaluation_figures"]


def _label(method: str) -> str:
    return method.replace("_", " ")


def _histograms(plt, inr, out: Path) -> None:
    n = len(CONTROLLER_NAMES)
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 3.2), sharey=True)
    bins = np.arange(-40, 41, 2.5)
    for ax, m in zip(axes, CONTROLLER_NAMES, strict=True):
        e = np.clip(
            [r.result.error_deg for r in inr if r.method == m and not r.result.dropped], -40, 40
        )
        ax.hist(e, bins=bins, color="tab:blue")
        ax.axvspan(-5, 5, color="tab:green", alpha=0.15)
        ax.set_title(_label(m), fontsize=9)
        ax.set_xlabel("final angle - target (deg)")
    axes[0].set_ylabel("trials")
    fig.tight_layout()
    fig.savefig(out / "final_error_histograms.png", dpi=110)
    plt.close(fig)


def _error_vs_target(plt, inr, targets_deg, out: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for m in CONTROLLER_NAMES:
        med = [
            np.median(
                [
                    abs(r.result.error_deg)
                    for r in inr
                    if r.method == m and r.spec.target_deg == t and not r.result.dropped
                ]
                or [np.nan]
            )
            for t in targets_deg
        ]
        ax.plot(targets_deg, med, marker="o", label=_label(m))
    ax.axhline(5, color="k", ls=":", lw=1)
    ax.set_xlabel("target (deg)")
    ax.set_ylabel("median |final error| (deg)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "error_vs_target.png", dpi=110)
    plt.close(fig)


def _traces(plt, inr, out: Path) -> None:
    n = len(CONTROLLER_NAMES)
    traced = [r for r in inr if r.result.trace]
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 3.4), sharey=True)
    for ax, m in zip(axes, CONTROLLER_NAMES, strict=True):
        for r in [r for r in traced if r.method == m]:
            tr = np.array(r.result.trace)
            (line,) = ax.plot(tr[:, 0], tr[:, 1], lw=1)
            if math.isfinite(r.result.t_close):
                i = min(int(np.searchsorted(tr[:, 0], r.result.t_close)), len(tr) - 1)
                ax.plot(tr[i, 0], tr[i, 1], "v", color=line.get_color())
            ax.axhline(r.spec.target_deg, color=line.get_color(), ls=":", lw=0.8)
        ax.set_title(_label(m), fontsize=9)
        ax.set_xlabel("time (s)")
    axes[0].set_ylabel("true angle (deg); v = re-close")
    fig.tight_layout()
    fig.savefig(out / "angle_traces.png", dpi=110)
    plt.close(fig)


def _unseen_errors(plt, records, set_name: str, out: Path) -> None:
    """Final error against the target for each model controller, coloured by family;
    drops at the plot's floor, infeasible trials left out."""
    methods = [m for m in CONTROLLER_NAMES if m.startswith("model_")]
    fig, axes = plt.subplots(1, len(methods), figsize=(4.5 * len(methods), 3.6), sharey=True)
    rs = [r for r in records if r.spec.object_set == set_name and r.feasible]
    families = sorted({object_family(r.spec.object) for r in rs})
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    for ax, m in zip(axes, methods, strict=True):
        for k, fam in enumerate(families):
            g = [r for r in rs if r.method == m and object_family(r.spec.object) == fam]
            err = [
                -40.0 if r.result.dropped else float(np.clip(r.result.error_deg, -40, 40))
                for r in g
            ]
            ax.scatter([r.spec.target_deg for r in g], err, s=14, color=colours[k % 10], label=fam)
        ax.axhspan(-5, 5, color="tab:green", alpha=0.15)
        ax.set_title(_label(m), fontsize=9)
        ax.set_xlabel("target (deg)")
    axes[0].set_ylabel("final - target (deg; drops at -40)")
    axes[-1].legend(fontsize=7)
    fig.suptitle(f"objects {set_name.replace('_', ' ')}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / f"{set_name}_errors.png", dpi=110)
    plt.close(fig)


def evaluation_figures(records, targets_deg, out: Path) -> None:
    """Error histograms, median error per target and angle traces of the first object set
    at the targets, and the unseen-object conditions' errors, into ``out``."""
    from slipkit.pivot.plots import plt

    names = list(dict.fromkeys(r.spec.object_set for r in records))
    fixed = [n for n in names if not n.startswith("unseen")]
    if fixed:
        first = [r for r in records if r.spec.object_set == fixed[0]]
        _histograms(plt, first, out)
        _error_vs_target(plt, first, targets_deg, out)
        _traces(plt, first, out)
    for name in names:
        if name.startswith("unseen"):
            _unseen_errors(plt, records, name, out)
