"""Summary, report and plots of ``slipkit evaluate --task rigidity``."""

from __future__ import annotations

import datetime as _dt
import math
import platform
from pathlib import Path

import numpy as np

from slipkit.core.runs import write_json, write_text
from slipkit.hand.experiments.rigidity import _classify, confusion

__all__ = ["summarise", "write_report", "report_from_run"]

_CLASSIFIERS = (("paper", "paper_deformable"), ("stiffness", "stiffness_deformable"))
_SHAPES = ("cylinder", "sphere", "box", "brick")


def _best_threshold_accuracy(rows: list[dict], key: str) -> tuple[float, float]:
    """The paper's rule with the threshold chosen on these very grasps (an upper bound)."""
    from slipkit.hand.control.rigidity import calibrate_threshold

    return calibrate_threshold([r[key] for r in rows], [r["deformable"] for r in rows])


def _round_rigid_curl(rows: list[dict]) -> dict:
    """Rigid cylinders and spheres: how often the raised threshold came only after the
    distal links curled (final load above the curl load), and what that did."""
    rr = [r for r in rows if r["shape"] in ("cylinder", "sphere") and not r["deformable"]]
    if not rr:
        return {}
    curled = [r for r in rr if max(r["final_load_n"]) >= r["distal_curl_load_n"]]
    flat = [r for r in rr if max(r["final_load_n"]) < r["distal_curl_load_n"]]
    return {
        "grasps": len(rr),
        "curled_share": len(curled) / len(rr),
        "median_load_change_curled_n": float(np.median([r["paper_score_n"] for r in curled]))
        if curled
        else None,
        "median_load_change_not_curled_n": float(np.median([r["paper_score_n"] for r in flat]))
        if flat
        else None,
        "firm_not_reached_share": float(np.mean([not r["firm_reached"] for r in rr])),
    }


def _sweep(cal: dict, sweep_rows: list[dict]) -> list[dict]:
    rows = [r for r in sweep_rows if not r.get("probe_failed")]
    _classify(rows, cal)
    out = []
    for key in sorted({(r["shape"], r["youngs_modulus_kpa"]) for r in rows}):
        sel = [r for r in rows if (r["shape"], r["youngs_modulus_kpa"]) == key]
        out.append(
            {
                "shape": key[0],
                "youngs_modulus_kpa": key[1],
                "true_stiffness_n_mm": sel[0]["true_stiffness_n_mm"],
                "grasps": len(sel),
                "paper_called_deformable": float(np.mean([r["paper_deformable"] for r in sel])),
                "stiffness_called_deformable": float(
                    np.mean([r["stiffness_deformable"] for r in sel])
                ),
                "median_compliance_mm_n": float(
                    np.median([r["compliance_mm_n"] or 0.0 for r in sel])
                ),
            }
        )
    return out


def summarise(
    cal: dict, test_rows: list[dict], grip_rows: list[dict], sweep_rows: list[dict] | None = None
) -> dict:
    rows = [r for r in test_rows if not r.get("probe_failed")]
    _classify(rows, cal)
    out: dict = {
        "grasps": len(test_rows),
        "probe_failed": len(test_rows) - len(rows),
        "calibration": {k: v for k, v in cal.items() if k != "calibration_objects"},
    }
    for name, key in _CLASSIFIERS:
        per_shape = {
            s: confusion([r for r in rows if r["shape"] == s], key)
            for s in _SHAPES
            if any(r["shape"] == s for r in rows)
        }
        per_object = {}
        for r in rows:
            per_object.setdefault(r["object_name"], []).append(r[key] == r["deformable"])
        out[name] = {
            "overall": confusion(rows, key),
            "per_shape": per_shape,
            "sharp_edged_rigid": confusion(
                [r for r in rows if r["shape"] in ("box", "brick") and not r["deformable"]], key
            ),
            "per_object_accuracy": {k: float(np.mean(v)) for k, v in per_object.items()},
        }
    if rows:
        thr, acc = _best_threshold_accuracy(rows, "paper_score_n")
        out["paper_best_threshold"] = {"threshold_n": thr, "accuracy": acc}
        round_rows = [r for r in rows if r["shape"] in ("cylinder", "sphere")]
        if round_rows:
            thr, acc = _best_threshold_accuracy(round_rows, "paper_score_n")
            out["paper_best_threshold_round"] = {"threshold_n": thr, "accuracy": acc}
        out["round_rigid_curl"] = _round_rigid_curl(rows)
        groups = {
            "sharp_rigid": [
                r for r in rows if r["shape"] in ("box", "brick") and not r["deformable"]
            ],
            "round_rigid": [
                r for r in rows if r["shape"] in ("cylinder", "sphere") and not r["deformable"]
            ],
            "round_deformable": [
                r for r in rows if r["shape"] in ("cylinder", "sphere") and r["deformable"]
            ],
        }
        soft_round = [
            r
            for r in rows
            if r["shape"] in ("cylinder", "sphere")
            and (not r["deformable"] or r["true_stiffness_n_mm"] < 1.0)
        ]
        if soft_round and len({r["deformable"] for r in soft_round}) == 2:
            out["paper_round_rigid_vs_sponge"] = confusion(soft_round, "paper_deformable")
        out["paper_groups"] = {
            k: {
                "grasps": len(v),
                "called_deformable": float(np.mean([r["paper_deformable"] for r in v])),
                "median_motor_travel_rad": float(
                    np.median([max(r["motor_travel_rad"]) for r in v])
                ),
                "median_load_change_n": float(np.median([r["paper_score_n"] for r in v])),
            }
            for k, v in groups.items()
            if v
        }
    out["sweep"] = _sweep(cal, sweep_rows or [])
    soft = [r for r in rows if r["deformable"] and r["compliance_mm_n"]]
    out["deformable_without_estimate"] = sum(
        1 for r in rows if r["deformable"] and not r["compliance_mm_n"]
    )
    if soft:
        est = np.array(
            [1.0 / r["compliance_mm_n"] if r["compliance_mm_n"] > 0 else math.inf for r in soft]
        )
        true = np.array([r["true_stiffness_n_mm"] for r in soft])
        rel = (est - true) / true
        finite = np.isfinite(rel)
        out["stiffness_estimate"] = {
            "grasps": len(soft),
            "median_abs_rel_error": float(np.median(np.abs(rel[finite]))) if finite.any() else None,
            "p90_abs_rel_error": float(np.quantile(np.abs(rel[finite]), 0.9))
            if finite.any()
            else None,
            "median_rel_error": float(np.median(rel[finite])) if finite.any() else None,
            "per_object": {
                name: {
                    "true_n_mm": float(
                        np.mean(
                            [r["true_stiffness_n_mm"] for r in soft if r["object_name"] == name]
                        )
                    ),
                    "estimate_median_n_mm": float(
                        np.median(
                            [1.0 / r["compliance_mm_n"] for r in soft if r["object_name"] == name]
                        )
                    ),
                }
                for name in sorted({r["object_name"] for r in soft})
            },
        }
    rigid = [r for r in rows if not r["deformable"]]
    if rigid:
        c = np.array(
            [r["compliance_mm_n"] if r["compliance_mm_n"] is not None else 0.0 for r in rigid]
        )
        out["rigid_compliance_mm_n"] = {
            "median": float(np.median(c)),
            "p95_abs": float(np.quantile(np.abs(c), 0.95)),
        }
    grips: dict = {}
    for r in grip_rows:
        if r.get("probe_failed"):
            continue
        cls = "deformable" if r["deformable"] else "rigid"
        g = grips.setdefault(
            f"{cls}|{r['method']}", {"n": 0, "held": 0, "comp": [], "grip": [], "load": []}
        )
        g["n"] += 1
        g["held"] += int(r["held"])
        g["comp"].append(r["hold_compression_mm"])
        g["grip"].append(r["hold_grip_n"])
        g["load"].append(r["load_n"])
    out["grip_study"] = {
        k: {
            "trials": v["n"],
            "held": v["held"] / v["n"],
            "mean_compression_mm": float(np.mean(v["comp"])),
            "median_grip_n": float(np.median(v["grip"])),
            "mean_load_n": float(np.mean(v["load"])),
        }
        for k, v in sorted(grips.items())
    }
    return out


def _matrix_md(c: dict) -> str:
    (tn, fp), (fn, tp) = c["matrix"]
    return (
        "| true \\ called | rigid | deformable |\n|---|---|---|\n"
        f"| rigid | {tn} | {fp} |\n| deformable | {fn} | {tp} |\n"
    )


def write_report(
    run: Path, cfg, cal: dict, test_rows, grip_rows, wall_s: float, sweep_rows=None
) -> Path:
    import mujoco

    def order(rows):  # completion order varies between pool runs; the report must not
        return sorted(
            rows or [],
            key=lambda r: (str(r.get("object_name")), r.get("seed", 0), str(r.get("method"))),
        )

    test_rows, grip_rows, sweep_rows = order(test_rows), order(grip_rows), order(sweep_rows)
    s = summarise(cal, test_rows, grip_rows, sweep_rows)
    s["wall_time_s"] = wall_s
    write_json(run / "summary.json", s)
    plots = _plots(
        run, cal, [r for r in test_rows if not r.get("probe_failed")], grip_rows, s["sweep"]
    )
    L = [
        f"<!-- slipkit evaluate --task rigidity, {_dt.date.today()}, {platform.machine()}, "
        f"mujoco {mujoco.__version__}, {wall_s:.0f} s -->",
        "# Rigid or deformable (paper 001, III.B / IV.C)",
        "",
        f"{s['grasps']} test grasps ({s['probe_failed']} without touch), "
        f"{cal.get('calibration_grasps', '?')} calibration grasps; {cfg.grasps} grasps per object, "
        f"each with its own seed (sensor gains, noise), mass (+-{cfg.mass_spread:.0%}) and grasp "
        f"depth (+-{cfg.depth_jitter_mm:g} mm). Thresholds maximise the balanced accuracy (mean of "
        "the rigid and the deformable recall) on the calibration grasps.",
        "",
        "The paper's grasp: close until a proximal sensor > 1.0, record the motor loads, "
        "close until 50.0, record them again. Paper's rule: deformable when the mean load "
        f"change of the two fingers exceeds **{cal['paper_threshold_n']:.1f} N** (chosen on the "
        "labelled calibration grasps, the paper's 'trial-and-error'). Stiffness classifier: "
        "the object's compliance between the fingers from motor load against proximal "
        f"closing; deformable above **{cal['compliance_threshold_mm_n']:.3f} mm/N**.",
        "",
        "## Accuracy on the held-out objects",
        "",
        "| classifier | all | " + " | ".join(_SHAPES) + " | sharp-edged rigid (box, brick) |",
        "|---|---|" + "---|" * len(_SHAPES) + "---|",
    ]
    for name, _ in _CLASSIFIERS:
        c = s[name]
        cells = [
            f"{c['per_shape'][sh]['accuracy']:.0%} ({c['per_shape'][sh]['n']})"
            if sh in c["per_shape"]
            else "-"
            for sh in _SHAPES
        ]
        sharp = c["sharp_edged_rigid"]
        L.append(
            f"| {name} | **{c['overall']['accuracy']:.0%}** ({c['overall']['n']}) | "
            + " | ".join(cells)
            + f" | {sharp['accuracy']:.0%} ({sharp['n']}) |"
        )
    undecided = s["stiffness"]["overall"].get("undecided", 0)
    L += [
        "",
        f"Grasps the stiffness classifier left undecided (too few usable samples; counted as "
        f"errors): {undecided}.",
    ]
    if "paper_best_threshold" in s:
        b = s["paper_best_threshold"]
        L += [
            "",
            f"The paper's rule with its threshold chosen on the test grasps themselves "
            f"({b['threshold_n']:.1f} N) reaches {b['accuracy']:.0%} (balanced)"
            + (": no threshold fixes it." if b["accuracy"] < 0.9 else "."),
        ]
    L += ["", "## The paper's result, side by side", ""]
    ps = s["paper"]["per_shape"]
    L += [
        "| finding (paper IV.C) | paper | slipkit (the paper's rule, calibrated threshold) |",
        "|---|---|---|",
        "| rigid sharp-edged toy brick called deformable | yes | "
        + (f"{1 - ps['brick']['accuracy']:.0%} of brick grasps" if "brick" in ps else "-")
        + " |",
        "| accurate on spherical and cylindrical objects | yes | "
        + " / ".join(f"{sh} {ps[sh]['accuracy']:.0%}" for sh in ("cylinder", "sphere") if sh in ps)
        + " |",
    ]
    curl = s.get("round_rigid_curl") or {}
    g = s.get("paper_groups", {})
    if curl and {"sharp_rigid", "round_rigid"} <= set(g):
        from slipkit.hand.sensors.barometer import BarometerConfig

        best = s.get("paper_best_threshold_round", {})
        bc = BarometerConfig()
        between = math.exp(-((bc.pitch_mm / 2) ** 2) / (2 * bc.spread_mm**2))
        sharp, rround = g["sharp_rigid"], g["round_rigid"]
        lc = curl["median_load_change_curled_n"]
        lf = curl["median_load_change_not_curled_n"]
        more = sharp["called_deformable"] > rround["called_deformable"]
        L += [
            "",
            f"Rigid sharp-edged objects (boxes, bricks) are called deformable in "
            f"{sharp['called_deformable']:.0%} of their grasps, rigid cylinders and spheres in "
            f"{rround['called_deformable']:.0%}"
            + (
                ": the paper's failure is reproduced, with its cause: the fingers do not wrap "
                "the flat faces at first contact and keep curling when the threshold is raised "
                f"(median motor travel {sharp['median_motor_travel_rad']:.2f} rad against "
                f"{rround['median_motor_travel_rad']:.2f} rad on rigid round objects), so the load "
                f"rises as for a soft object (median change {sharp['median_load_change_n']:.0f} N "
                f"against {rround['median_load_change_n']:.0f} N)."
                if more
                else ": the paper's failure on sharp-edged objects is not reproduced here."
            ),
            "",
            "Accuracy on round objects (the paper: accurate) is **not** reproduced in this hand. "
            f"In {curl['curled_share']:.0%} of the rigid cylinder and sphere grasps the 50.0 level "
            "came only after the motor load passed the distal links' curl load: the contact sat "
            f"between two barometers, each of which then sees {between:.0%} of the load it would "
            "see on top of it, so the fingers curled around the rigid object as well (median "
            "load change "
            + (f"{lc:.0f} N" if lc is not None else "-")
            + " against "
            + (f"{lf:.0f} N" if lf is not None else "-")
            + f" without curling; 50.0 never reached in {curl['firm_not_reached_share']:.0%})."
            + (
                f" Deformable cylinders and spheres are called rigid in "
                f"{1 - g['round_deformable']['called_deformable']:.0%} of their grasps."
                if "round_deformable" in g
                else ""
            )
            + (
                " Against sponge-soft round objects only (squeeze stiffness below 1 N/mm) and the "
                f"rigid ones, it is right in {s['paper_round_rigid_vs_sponge']['accuracy']:.0%} of "
                "the grasps: the paper's objects may have been of that kind."
                if "paper_round_rigid_vs_sponge" in s
                else ""
            )
            + " Even with its threshold chosen on the round test grasps themselves the rule "
            f"reaches {best.get('accuracy', math.nan):.0%} (balanced) on them. The 50.0 level is "
            "in this sensor model's units (20 counts per newton on a sensor); the TakkTile's "
            "scale is not known, which is the main caveat of this comparison.",
        ]
    L.append("")
    for name, _ in _CLASSIFIERS:
        L += [f"### Confusion matrices: {name}", ""]
        for sh, c in s[name]["per_shape"].items():
            L += [f"**{sh}** ({c['accuracy']:.0%})", "", _matrix_md(c)]
    L += [
        "### Per object (share classified correctly)",
        "",
        "| object | paper | stiffness |",
        "|---|---|---|",
    ]
    for obj in s["paper"]["per_object_accuracy"]:
        L.append(
            f"| {obj} | {s['paper']['per_object_accuracy'][obj]:.0%} | "
            f"{s['stiffness']['per_object_accuracy'][obj]:.0%} |"
        )
    if "stiffness_estimate" in s:
        e = s["stiffness_estimate"]
        L += [
            "",
            "## Continuous stiffness estimate",
            "",
            f"Deformable test grasps with an estimate: {e['grasps']} (without: "
            f"{s['deformable_without_estimate']}); |relative error| median "
            f"{e['median_abs_rel_error']:.0%}, p90 {e['p90_abs_rel_error']:.0%} (signed median "
            f"{e['median_rel_error']:+.0%}). Rigid objects: compliance median "
            f"{s['rigid_compliance_mm_n']['median']:.4f} mm/N, p95 |c| "
            f"{s['rigid_compliance_mm_n']['p95_abs']:.4f} mm/N (the contacts' own softness and the "
            "encoders' noise).",
            "",
            "| object | true squeeze stiffness N/mm | estimate (median) N/mm |",
            "|---|---|---|",
        ]
        for obj, v in e["per_object"].items():
            L.append(f"| {obj} | {v['true_n_mm']:.2f} | {v['estimate_median_n_mm']:.2f} |")
    if s["sweep"]:
        L += [
            "",
            "## Detection limit: share called deformable against stiffness",
            "",
            "| shape | E kPa | squeeze stiffness N/mm | grasps | paper | stiffness classifier | "
            "median compliance mm/N |",
            "|---|---|---|---|---|---|---|",
        ]
        for v in s["sweep"]:
            L.append(
                f"| {v['shape']} | {v['youngs_modulus_kpa']:g} | {v['true_stiffness_n_mm']:.1f} | "
                f"{v['grasps']} | {v['paper_called_deformable']:.0%} | "
                f"{v['stiffness_called_deformable']:.0%} | {v['median_compliance_mm_n']:.3f} |"
            )
        outside = sorted({v["youngs_modulus_kpa"] for v in s["sweep"]})
        outside = [e for e in outside if not 30.0 <= e <= 1000.0]
        if outside:
            L += [
                "",
                "The reduced model's stiffness law is fitted to the flex reference at 30-1000 kPa; "
                f"the rows at {', '.join(f'{e:g}' for e in outside)} kPa extrapolate it.",
            ]
        p95 = s.get("rigid_compliance_mm_n", {}).get("p95_abs", math.nan)
        L += [
            "",
            f"Rigid objects read up to {p95:.3f} mm/N (p95): the contacts' own softness and "
            "the encoders' noise. A deformable object much stiffer than 1 / threshold "
            f"({1.0 / cal['compliance_threshold_mm_n']:.1f} N/mm) looks rigid to this hand.",
        ]
    if s["grip_study"]:
        L += [
            "",
            "## Grip study: the class in the grip controller",
            "",
            f"Fixed grip: every object held at motor load {cal['fixed_load_n']:.1f} N (the least "
            "load that held every calibration object, x margin). Class-aware: objects the "
            f"stiffness classifier calls deformable are held at {cal['deformable_load_n']:.1f} N "
            "(the same rule over the deformable calibration objects, which are lighter: "
            "the lower load is calibrated, not assumed). Objects called rigid get the fixed "
            "load under both grips, so the rigid rows differ only where an object was called "
            "deformable. Movement: lift, hold, carry.",
            "",
            "| objects | grip | trials | held | mean compression mm | median grip N | mean load N |",
            "|---|---|---|---|---|---|---|",
        ]
        for k, v in s["grip_study"].items():
            cls, method = k.split("|")
            L.append(
                f"| {cls} | {method} | {v['trials']} | {v['held']:.0%} | "
                f"{v['mean_compression_mm']:.2f} | {v['median_grip_n']:.2f} | {v['mean_load_n']:.1f} |"
            )
    L += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in plots]
    path = write_text(run / "report.md", "\n".join(L) + "\n")
    print(
        f"  accuracy on held-out objects: paper {s['paper']['overall']['accuracy']:.0%}, "
        f"stiffness {s['stiffness']['overall']['accuracy']:.0%}; sharp-edged rigid: paper "
        f"{s['paper']['sharp_edged_rigid']['accuracy']:.0%}, stiffness "
        f"{s['stiffness']['sharp_edged_rigid']['accuracy']:.0%}"
    )
    return path


def _plots(
    run: Path, cal: dict, rows: list[dict], grip_rows: list[dict], sweep: list[dict]
) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    shapes = [sh for sh in _SHAPES if any(r["shape"] == sh for r in rows)]
    # scores per shape, both classifiers, with the thresholds
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (key, thr, label) in zip(
        axes,
        (
            ("paper_score_n", cal["paper_threshold_n"], "motor load change N (paper)"),
            ("compliance_mm_n", cal["compliance_threshold_mm_n"], "compliance mm/N (stiffness)"),
        ),
        strict=True,
    ):
        for i, sh in enumerate(shapes):
            for deformable, color in ((False, "tab:blue"), (True, "tab:orange")):
                v = [
                    r[key] or 0.0
                    for r in rows
                    if r["shape"] == sh and r["deformable"] == deformable
                ]
                x = (
                    i
                    + (0.15 if deformable else -0.15)
                    + np.random.default_rng(i).uniform(-0.06, 0.06, len(v))
                )
                ax.scatter(
                    x,
                    v,
                    s=12,
                    color=color,
                    label=("deformable" if deformable else "rigid") if i == 0 else None,
                )
        ax.axhline(thr, color="k", ls="--", lw=1, label="calibrated threshold")
        ax.set_xticks(range(len(shapes)), shapes)
        ax.set_ylabel(label)
        if key == "compliance_mm_n":
            ax.set_yscale("symlog", linthresh=0.02)
        ax.legend(fontsize=8)
    fig.suptitle("Classification scores of the held-out grasps")
    fig.tight_layout()
    paths.append(run / "scores.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    # confusion matrices
    fig, axes = plt.subplots(2, len(shapes), figsize=(2.6 * len(shapes), 5.2), squeeze=False)
    for i, (name, key) in enumerate(_CLASSIFIERS):
        for j, sh in enumerate(shapes):
            c = confusion([r for r in rows if r["shape"] == sh], key)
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
    fig.tight_layout()
    paths.append(run / "confusion.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    # stiffness estimate against the truth
    soft = [
        r for r in rows if r["deformable"] and r["compliance_mm_n"] and r["compliance_mm_n"] > 0
    ]
    if soft:
        fig, ax = plt.subplots(figsize=(5, 4.5))
        for sh, mk in zip(("cylinder", "sphere", "box"), "os^", strict=True):
            pts = [
                (r["true_stiffness_n_mm"], 1.0 / r["compliance_mm_n"])
                for r in soft
                if r["shape"] == sh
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
        fig.tight_layout()
        paths.append(run / "stiffness_estimate.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    # detection limit
    if sweep:
        fig, ax = plt.subplots(figsize=(6, 4))
        for sh, mk in zip(("cylinder", "sphere", "box"), "os^", strict=True):
            pts = sorted(
                ((v["true_stiffness_n_mm"], v) for v in sweep if v["shape"] == sh),
                key=lambda p: p[0],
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
        ax.axvline(
            1.0 / cal["compliance_threshold_mm_n"], color="k", ls="--", lw=1, label="1 / threshold"
        )
        ax.set_xscale("log")
        ax.set_xlabel("true squeeze stiffness N/mm (deformable objects)")
        ax.set_ylabel("share called deformable")
        ax.legend(fontsize=7)
        fig.tight_layout()
        paths.append(run / "detection_limit.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    # grip study: compression per object and grip
    g = [r for r in grip_rows if not r.get("probe_failed") and r["deformable"]]
    if g:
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
        fig.tight_layout()
        paths.append(run / "grip_deformation.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def report_from_run(run: str | Path) -> Path:
    """Render ``report.md``, ``summary.json`` and the plots again from a run folder's
    ``config.json``, ``calibration.json`` and ``trials.jsonl`` (e.g. after Ctrl-C)."""
    import json

    from slipkit.core.config import ConfigError, from_dict
    from slipkit.hand.experiments.rigidity import RigidityConfig

    run = Path(run)
    for name in ("config.json", "calibration.json", "trials.jsonl"):
        if not (run / name).is_file():
            raise ConfigError(f"run folder {str(run)!r} has no {name}")
    cfg = from_dict(RigidityConfig, json.loads((run / "config.json").read_text())["rigidity"])
    cal = json.loads((run / "calibration.json").read_text())
    rows = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines() if line]
    by = {k: [r for r in rows if r.get("split") == k] for k in ("test", "grip", "sweep")}
    wall = (
        json.loads((run / "summary.json").read_text()).get("wall_time_s", 0.0)
        if (run / "summary.json").is_file()
        else 0.0
    )
    return write_report(run, cfg, cal, by["test"], by["grip"], wall, by["sweep"])
