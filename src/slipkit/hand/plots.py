"""Plots of the hand evaluations (paper 001): sensor traces, ROC curves, slip per object
(hold); classification scores, confusion matrices, the stiffness estimate, the detection
limit and the grip study's deformation (rigidity). Each takes trial records (mappings).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from slipkit.hand.interface import GRASP_FINGERS, N_PROXIMAL  # noqa: E402

__all__ = ["plot_sensor_traces", "plot_roc", "plot_slip_per_object", "rigidity_plots"]


def plot_sensor_traces(trials: list[dict], path: str | Path, dt: float = 0.004) -> Path:
    """One panel per trial: proximal pressures of both grasping fingers, the detector's
    alarms (red ticks), the true slip (grey band) and the slip distance."""
    n = len(trials)
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.4 * n), squeeze=False, sharex=True)
    for ax, trial in zip(axes[:, 0], trials, strict=True):
        tr = trial["trace"]
        t = np.arange(len(tr["label"])) * dt
        p = np.asarray(tr["pressure"], float)
        for k, style in zip(GRASP_FINGERS, ("-", "--"), strict=True):
            for i in range(N_PROXIMAL):
                ax.plot(t, p[:, k, i], style, lw=0.8, color=plt.cm.viridis(i / (N_PROXIMAL - 1)))
        top = max(5.0, float(p[:, list(GRASP_FINGERS), :N_PROXIMAL].max()) * 1.1)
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
    solid, dashed = GRASP_FINGERS
    axes[-1, 0].set_xlabel(f"time from release (s); solid: finger {solid}, dashed: finger {dashed}")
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


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _scores(run: Path, cal, rows: list[dict], shapes: list[str]) -> Path:
    """Scores per shape, both classifiers, with the thresholds."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    panels = (
        ("paper_score_n", cal.paper_threshold_n, "motor load change N (paper)"),
        ("compliance_mm_n", cal.compliance_threshold_mm_n, "compliance mm/N (stiffness)"),
    )
    for ax, (key, thr, label) in zip(axes, panels, strict=True):
        for i, sh in enumerate(shapes):
            for deformable, color in ((False, "tab:blue"), (True, "tab:orange")):
                v = [
                    r[key] or 0.0
                    for r in rows
                    if r["shape"] == sh and r["deformable"] == deformable
                ]
                jitter = np.random.default_rng(i).uniform(-0.06, 0.06, len(v))
                x = i + (0.15 if deformable else -0.15) + jitter
                name = ("deformable" if deformable else "rigid") if i == 0 else None
                ax.scatter(x, v, s=12, color=color, label=name)
        ax.axhline(thr, color="k", ls="--", lw=1, label="calibrated threshold")
        ax.set_xticks(range(len(shapes)), shapes)
        ax.set_ylabel(label)
        if key == "compliance_mm_n":
            ax.set_yscale("symlog", linthresh=0.02)
        ax.legend(fontsize=8)
    fig.suptitle("Classification scores of the held-out grasps")
    return _save(fig, run / "scores.png")


def _confusion(run: Path, per_shape: dict[str, dict[str, dict]], shapes: list[str]) -> Path:
    """Confusion matrices per classifier (rows) and shape (columns)."""
    fig, axes = plt.subplots(2, len(shapes), figsize=(2.6 * len(shapes), 5.2), squeeze=False)
    for i, (name, by_shape) in enumerate(per_shape.items()):
        for j, sh in enumerate(shapes):
            c = by_shape[sh]
            m = np.asarray(c["matrix"])
            ax = axes[i, j]
            ax.imshow(m, cmap="Blues", vmin=0, vmax=max(1, m.max()))
            for a in range(2):
                for b in range(2):
                    ax.text(b, a, str(m[a, b]), ha="center", va="center")
            ax.set_xticks([0, 1], ["rigid", "deform."])
            ax.set_yticks([0, 1], ["rigid", "deform."])
            ax.set_title(f"{name}: {sh} ({c['accuracy']:.0%})", fontsize=9)
            if j == 0:
                ax.set_ylabel("true")
            if i == 1:
                ax.set_xlabel("called")
    return _save(fig, run / "confusion.png")


_MARKS = (("cylinder", "o"), ("sphere", "s"), ("box", "^"))


def _stiffness(run: Path, soft: list[dict]) -> Path:
    """The stiffness estimate against the truth (deformable grasps)."""
    fig, ax = plt.subplots(figsize=(5, 4.5))
    for sh, mk in _MARKS:
        pts = [
            (r["true_stiffness_n_mm"], 1.0 / r["compliance_mm_n"]) for r in soft if r["shape"] == sh
        ]
        if pts:
            t, e = zip(*pts, strict=True)
            ax.scatter(t, e, marker=mk, s=16, label=sh)
    lo = min(r["true_stiffness_n_mm"] for r in soft) / 2
    hi = max(r["true_stiffness_n_mm"] for r in soft) * 2
    ax.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("true squeeze stiffness N/mm")
    ax.set_ylabel("estimated N/mm")
    ax.legend()
    return _save(fig, run / "stiffness_estimate.png")


def _detection(run: Path, cal, sweep: list[dict]) -> Path:
    """Share called deformable against the true stiffness (the sweep)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for sh, mk in _MARKS:
        pts = sorted(
            ((v["true_stiffness_n_mm"], v) for v in sweep if v["shape"] == sh), key=lambda p: p[0]
        )
        if not pts:
            continue
        k = [p[0] for p in pts]
        ax.plot(
            k,
            [p[1]["stiffness_called_deformable"] for p in pts],
            marker=mk,
            label=f"stiffness: {sh}",
        )
        ax.plot(
            k,
            [p[1]["paper_called_deformable"] for p in pts],
            marker=mk,
            ls=":",
            alpha=0.6,
            label=f"paper: {sh}",
        )
    ax.axvline(1.0 / cal.compliance_threshold_mm_n, color="k", ls="--", lw=1, label="1 / threshold")
    ax.set_xscale("log")
    ax.set_xlabel("true squeeze stiffness N/mm (deformable objects)")
    ax.set_ylabel("share called deformable")
    ax.legend(fontsize=7)
    return _save(fig, run / "detection_limit.png")


def _grip_deformation(run: Path, g: list[dict]) -> Path:
    """Mean compression of the deformable objects while held: fixed vs class-aware grip."""
    names = sorted({r["object_name"] for r in g})
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2, 4))
    for k, (method, color) in enumerate((("fixed", "tab:red"), ("class-aware", "tab:green"))):
        vals = [
            np.mean(
                [
                    r["hold_compression_mm"]
                    for r in g
                    if r["object_name"] == n and r["method"] == method
                ]
                or [0]
            )
            for n in names
        ]
        ax.bar(np.arange(len(names)) + (k - 0.5) * 0.38, vals, 0.38, color=color, label=method)
    ax.set_xticks(range(len(names)), names, rotation=30, ha="right")
    ax.set_ylabel("mean compression while held, mm")
    ax.set_title("Deformation of the deformable objects: fixed vs class-aware grip")
    ax.legend()
    return _save(fig, run / "grip_deformation.png")


def rigidity_plots(
    run: Path,
    cal,
    rows: list[dict],
    grip_rows: list[dict],
    sweep: list[dict],
    per_shape: dict[str, dict[str, dict]],
    shapes_order: tuple[str, ...],
) -> list[Path]:
    """The rigidity evaluation's plots; ``per_shape``: classifier -> shape -> confusion."""
    shapes = [sh for sh in shapes_order if any(r["shape"] == sh for r in rows)]
    paths = [_scores(run, cal, rows, shapes), _confusion(run, per_shape, shapes)]
    soft = [
        r for r in rows if r["deformable"] and r["compliance_mm_n"] and r["compliance_mm_n"] > 0
    ]
    if soft:
        paths.append(_stiffness(run, soft))
    if sweep:
        paths.append(_detection(run, cal, sweep))
    g = [r for r in grip_rows if not r.get("probe_failed") and r["deformable"]]
    if g:
        paths.append(_grip_deformation(run, g))
    return paths
