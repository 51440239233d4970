"""Summary and report of ``slipkit evaluate --task rigidity`` (paper 001, III.B / IV.C).

:func:`summarise` turns the grasp records (the lines of ``trials.jsonl``) and the
calibration into a :class:`RigiditySummary` (``summary.json``); the report is a list of
section renderers over it, each built with :func:`~slipkit.core.report.markdown_table`,
every number in its prose rendered from the summary, the calibration or the configuration.
The plots are in :mod:`slipkit.hand.plots`.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import importlib.metadata
import math
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.report import join_sections, markdown_table, num, pct
from slipkit.core.runs import write_json, write_text
from slipkit.hand.control.rigidity import (
    PaperRigidityClassifier,
    RigidityProbeConfig,
    StiffnessClassifier,
    calibrate_threshold,
)
from slipkit.hand.experiments.records import json_ready
from slipkit.hand.experiments.rigidity_calibration import RigidityCalibration
from slipkit.hand.interface import GRASP_FINGERS
from slipkit.hand.objects import SHAPES as _OBJECT_SHAPES
from slipkit.hand.plots import rigidity_plots
from slipkit.hand.sensors.barometer import BarometerConfig

__all__ = [
    "RigidityRunData",
    "RigiditySummary",
    "ClassifierSummary",
    "confusion",
    "classify",
    "summarise",
    "write_report",
]

CLASSIFIERS = (("paper", "paper_deformable"), ("stiffness", "stiffness_deformable"))
SHAPES = _OBJECT_SHAPES
_ROUND = ("cylinder", "sphere")
_SHARP = ("box", "brick")
#: round deformable objects softer than this (N/mm) count as sponge-soft
_SPONGE_N_MM = 1.0
#: a best-threshold accuracy below this: "no threshold fixes it"
_FIXABLE_ACCURACY = 0.9
#: Young's moduli the reduced model's stiffness law was fitted on (the flex reference), kPa
_FIT_RANGE_KPA = (30.0, 1000.0)


@dataclass
class RigidityRunData:
    """What a run (or a run folder) holds for the report."""

    grasps: int
    mass_spread: float
    depth_jitter_mm: float
    probe: RigidityProbeConfig = field(default_factory=RigidityProbeConfig)
    cal: RigidityCalibration | None = None
    test: list[dict] = field(default_factory=list)
    grip: list[dict] = field(default_factory=list)
    sweep: list[dict] = field(default_factory=list)
    wall_s: float = 0.0


# ---------------------------------------------------------------------- metrics
def confusion(rows: list[dict], called: str) -> dict[str, Any]:
    """Confusion matrix (rows: true rigid / deformable; columns: called rigid / deformable).
    A grasp the classifier left undecided (``None``) counts as an error."""
    m = np.zeros((2, 2), dtype=int)
    undecided = 0
    for r in rows:
        if r.get(called) is None:  # undecided, or no probe (touch failed): an error
            undecided += 1
            continue
        m[int(bool(r["deformable"])), int(bool(r[called]))] += 1
    n = int(m.sum()) + undecided
    return {
        "matrix": m.tolist(),
        "n": n,
        "accuracy": float(np.trace(m) / n) if n else math.nan,
        "rigid_as_deformable": int(m[0, 1]),
        "deformable_as_rigid": int(m[1, 0]),
        "undecided": undecided,
    }


def classify(rows: list[dict], cal: RigidityCalibration) -> None:
    """Both classifiers' decisions on recorded grasps, with the calibrated thresholds."""
    paper = PaperRigidityClassifier(threshold_n=cal.paper_threshold_n, fingers=GRASP_FINGERS)
    stiff = StiffnessClassifier(cal.compliance_threshold_mm_n)
    for r in rows:
        if r.get("probe_failed"):
            continue
        r["paper_deformable"] = paper.decide(r["paper_score_n"])
        # None: too few usable samples, the classifier abstains
        r["stiffness_deformable"] = stiff.decide(r["compliance_mm_n"])


def _best_threshold(rows: list[dict]) -> dict[str, float]:
    """The paper's rule with the threshold chosen on these very grasps (an upper bound)."""
    thr, acc = calibrate_threshold(
        [r["paper_score_n"] for r in rows], [r["deformable"] for r in rows]
    )
    return {"threshold_n": thr, "accuracy": acc}


def _median_or_none(xs) -> float | None:
    return float(np.median(xs)) if xs else None


def _round_rigid_curl(rows: list[dict]) -> dict:
    """Rigid cylinders and spheres: how often the raised threshold came only after the
    distal links curled (final load above the curl load), and what that did."""
    rr = [r for r in rows if r["shape"] in _ROUND and not r["deformable"]]
    if not rr:
        return {}
    curled = [r for r in rr if max(r["final_load_n"]) >= r["distal_curl_load_n"]]
    flat = [r for r in rr if max(r["final_load_n"]) < r["distal_curl_load_n"]]
    return {
        "grasps": len(rr),
        "curled_share": len(curled) / len(rr),
        "median_load_change_curled_n": _median_or_none([r["paper_score_n"] for r in curled]),
        "median_load_change_not_curled_n": _median_or_none([r["paper_score_n"] for r in flat]),
        "firm_not_reached_share": float(np.mean([not r["firm_reached"] for r in rr])),
    }


def _sweep(cal: RigidityCalibration, sweep_rows: list[dict]) -> list[dict]:
    rows = [r for r in sweep_rows if not r.get("probe_failed")]
    classify(rows, cal)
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
                    np.mean([bool(r["stiffness_deformable"]) for r in sel])  # undecided: no
                ),
                "median_compliance_mm_n": float(
                    np.median([r["compliance_mm_n"] or 0.0 for r in sel])
                ),
            }
        )
    return out


@dataclass
class ClassifierSummary:
    """One classifier on the held-out grasps."""

    overall: dict
    per_shape: dict[str, dict]
    sharp_edged_rigid: dict
    per_object_accuracy: dict[str, float]


def _classifier(rows: list[dict], key: str) -> ClassifierSummary:
    per_object: dict[str, list] = {}
    for r in rows:
        per_object.setdefault(r["object_name"], []).append(r[key] == r["deformable"])
    return ClassifierSummary(
        overall=confusion(rows, key),
        per_shape={
            s: confusion([r for r in rows if r["shape"] == s], key)
            for s in SHAPES
            if any(r["shape"] == s for r in rows)
        },
        sharp_edged_rigid=confusion(
            [r for r in rows if r["shape"] in _SHARP and not r["deformable"]], key
        ),
        per_object_accuracy={k: float(np.mean(v)) for k, v in per_object.items()},
    )


@dataclass(frozen=True)
class GripStudyCell:
    """One class and grip of the grip study: trials, share held, compression, grip, load."""

    trials: int
    held: float
    mean_compression_mm: float
    median_grip_n: float
    mean_load_n: float


@dataclass(frozen=True)
class EstimateSummary:
    """The compliance estimate against the true stiffness on deformable test grasps;
    ``per_object``: name -> ``true_n_mm``, ``estimate_median_n_mm``."""

    grasps: int
    median_abs_rel_error: float | None
    p90_abs_rel_error: float | None
    median_rel_error: float | None
    per_object: dict[str, dict[str, float]]


@dataclass
class RigiditySummary:
    """``summary.json`` of the rigidity evaluation (None sections are left out)."""

    grasps: int
    probe_failed: int
    calibration: dict[str, Any]
    paper: ClassifierSummary
    stiffness: ClassifierSummary
    sweep: list[dict[str, Any]]
    deformable_without_estimate: int
    grip_study: dict[str, GripStudyCell]
    paper_best_threshold: dict | None = None
    paper_best_threshold_round: dict | None = None
    round_rigid_curl: dict | None = None
    paper_round_rigid_vs_sponge: dict | None = None
    paper_groups: dict | None = None
    stiffness_estimate: EstimateSummary | None = None
    rigid_compliance_mm_n: dict | None = None
    #: issue 13: the measured detection limit, accuracies with every grasp counted
    detection_limit: dict | None = None
    all_grasps: dict | None = None
    by_stiffness_band: dict | None = None
    touch: dict | None = None
    second_squeezes: int = 0
    #: the probe's duration over the test grasps (simulated seconds): median, p90
    probe_time_s: dict | None = None
    wall_time_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


def _paper_groups(rows: list[dict]) -> dict:
    groups = {
        "sharp_rigid": [r for r in rows if r["shape"] in _SHARP and not r["deformable"]],
        "round_rigid": [r for r in rows if r["shape"] in _ROUND and not r["deformable"]],
        "round_deformable": [r for r in rows if r["shape"] in _ROUND and r["deformable"]],
    }
    return {
        k: {
            "grasps": len(v),
            "called_deformable": float(np.mean([r["paper_deformable"] for r in v])),
            "median_motor_travel_rad": float(np.median([max(r["motor_travel_rad"]) for r in v])),
            "median_load_change_n": float(np.median([r["paper_score_n"] for r in v])),
        }
        for k, v in groups.items()
        if v
    }


def _paper_sections(s: RigiditySummary, rows: list[dict]) -> None:
    if not rows:
        return
    s.paper_best_threshold = _best_threshold(rows)
    round_rows = [r for r in rows if r["shape"] in _ROUND]
    if round_rows:
        s.paper_best_threshold_round = _best_threshold(round_rows)
    s.round_rigid_curl = _round_rigid_curl(rows)
    soft_round = [
        r for r in round_rows if not r["deformable"] or r["true_stiffness_n_mm"] < _SPONGE_N_MM
    ]
    if soft_round and len({r["deformable"] for r in soft_round}) == 2:
        s.paper_round_rigid_vs_sponge = confusion(soft_round, "paper_deformable")
    s.paper_groups = _paper_groups(rows)


def _stiffness_estimate(soft: list[dict]) -> EstimateSummary:
    est = np.array(
        [1.0 / r["compliance_mm_n"] if r["compliance_mm_n"] > 0 else math.inf for r in soft]
    )
    true = np.array([r["true_stiffness_n_mm"] for r in soft])
    rel = (est - true) / true
    finite = np.isfinite(rel)
    a = np.abs(rel[finite])
    per_object = {}
    for name in sorted({r["object_name"] for r in soft}):
        mine = [r for r in soft if r["object_name"] == name]
        per_object[name] = {
            "true_n_mm": float(np.mean([r["true_stiffness_n_mm"] for r in mine])),
            "estimate_median_n_mm": float(np.median([1.0 / r["compliance_mm_n"] for r in mine])),
        }
    return EstimateSummary(
        grasps=len(soft),
        median_abs_rel_error=float(np.median(a)) if finite.any() else None,
        p90_abs_rel_error=float(np.quantile(a, 0.9)) if finite.any() else None,
        median_rel_error=float(np.median(rel[finite])) if finite.any() else None,
        per_object=per_object,
    )


def _grip_study(grip_rows: list[dict]) -> dict[str, GripStudyCell]:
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
    return {
        k: GripStudyCell(
            trials=v["n"],
            held=v["held"] / v["n"],
            mean_compression_mm=float(np.mean(v["comp"])),
            median_grip_n=float(np.median(v["grip"])),
            mean_load_n=float(np.mean(v["load"])),
        )
        for k, v in sorted(grips.items())
    }


def detection_limit(sweep: list[dict], cal: RigidityCalibration) -> dict[str, Any]:
    """Where the stiffness classifier stops seeing deformation, measured on the sweep: per
    shape the squeeze stiffness (N/mm) at which the share called deformable falls through
    50% (log-interpolated between swept stiffnesses; None: no crossing in the sweep), the
    lowest of them (``limit_n_mm``: below it every swept shape is seen), and the
    threshold's own 1 / compliance."""
    per_shape: dict[str, float | None] = {}
    for shape in sorted({v["shape"] for v in sweep}):
        pts = sorted((v["true_stiffness_n_mm"], v["stiffness_called_deformable"])
                     for v in sweep if v["shape"] == shape)  # fmt: skip
        per_shape[shape] = None
        for (k0, c0), (k1, c1) in zip(pts, pts[1:], strict=False):
            if c0 >= 0.5 > c1:
                u = (c0 - 0.5) / (c0 - c1)
                per_shape[shape] = float(math.exp(math.log(k0) + u * math.log(k1 / k0)))
                break
    found = [v for v in per_shape.values() if v is not None]
    return {
        "per_shape_n_mm": per_shape,
        "limit_n_mm": min(found) if found else None,
        "threshold_limit_n_mm": 1.0 / cal.compliance_threshold_mm_n,
    }


def _band(r: dict, limits: dict) -> str:
    """The grasp's stiffness band against its shape's detection limit (``limits``: shape
    -> N/mm, ``""`` -> the default)."""
    if not r["deformable"]:
        return "rigid"
    limit = limits.get(r["shape"]) or limits[""]
    k = r.get("true_stiffness_n_mm") or math.inf
    if k <= limit / 2:
        return "soft (<= limit / 2)"
    return "near the limit (limit / 2 .. limit)" if k <= limit else "beyond the limit"


_BANDS = ("rigid", "soft (<= limit / 2)", "near the limit (limit / 2 .. limit)", "beyond the limit")


def _every_grasp(s: RigiditySummary, test_rows: list[dict], limit: dict) -> None:
    """Accuracies over every test grasp (a grasp without touch and an undecided one are
    errors), per stiffness band against the detection limit of the grasp's shape, and the
    headline: rigid objects and deformable ones up to the limit."""
    s.all_grasps, s.by_stiffness_band = {}, {}
    for name, key in CLASSIFIERS:
        s.all_grasps[name] = confusion(test_rows, key)
        s.by_stiffness_band[name] = {
            b: confusion([r for r in test_rows if _band(r, limit) == b], key)
            for b in _BANDS
            if any(_band(r, limit) == b for r in test_rows)
        }
        within = [r for r in test_rows if _band(r, limit) != "beyond the limit"]
        s.all_grasps[f"{name}_within_limit"] = confusion(within, key)
    rules = [r.get("touch_rules") or {} for r in test_rows if not r.get("probe_failed")]
    s.touch = {
        "grasps": len(test_rows),
        "completed": len(rules),
        "load_fallback_grasps": sum(1 for t in rules if "load" in t.values()),
    }
    s.second_squeezes = sum(1 for r in test_rows if r.get("second_squeeze"))
    times = [r["probe_time_s"] for r in test_rows if r.get("probe_time_s") is not None]
    if times:
        s.probe_time_s = {
            "median": float(np.median(times)),
            "p90": float(np.quantile(times, 0.9)),
        }


#: the sweep's grasps per modulus before session 8 (the limit from them is reported too)
_FEW_SWEEP_GRASPS = 3


def _fewer_grasps(cal: RigidityCalibration, test_rows: list[dict], sweep_rows: list[dict]):
    """The limits measured on the sweep's first :data:`_FEW_SWEEP_GRASPS` grasps per shape
    and modulus (its seeds are the same at every modulus) and the stiffness classifier's
    accuracy within them: how far fewer grasps move the limit (None: the sweep has no more
    grasps than that)."""
    seeds = sorted({r["seed"] for r in sweep_rows})
    if len(seeds) <= _FEW_SWEEP_GRASPS:
        return None
    few = [r for r in sweep_rows if r["seed"] in seeds[:_FEW_SWEEP_GRASPS]]
    per = detection_limit(_sweep(cal, few), cal)["per_shape_n_mm"]
    limits = {**per, "": 1.0 / cal.compliance_threshold_mm_n}
    within = [r for r in test_rows if _band(r, limits) != "beyond the limit"]
    return {
        "grasps_per_modulus": _FEW_SWEEP_GRASPS,
        "per_shape_n_mm": per,
        "stiffness_within_limit": confusion(within, "stiffness_deformable"),
    }


def summarise(
    cal: RigidityCalibration,
    test_rows: list[dict],
    grip_rows: list[dict],
    sweep_rows: list[dict] | None = None,
) -> RigiditySummary:
    rows = [r for r in test_rows if not r.get("probe_failed")]
    classify(rows, cal)
    s = RigiditySummary(
        grasps=len(test_rows),
        probe_failed=len(test_rows) - len(rows),
        calibration=cal.summary(),
        paper=_classifier(rows, "paper_deformable"),
        stiffness=_classifier(rows, "stiffness_deformable"),
        sweep=_sweep(cal, sweep_rows or []),
        deformable_without_estimate=sum(
            1 for r in rows if r["deformable"] and not r["compliance_mm_n"]
        ),
        grip_study=_grip_study(grip_rows),
    )
    _paper_sections(s, rows)
    if s.sweep:
        s.detection_limit = detection_limit(s.sweep, cal)
    lim = s.detection_limit or {}
    limits = {**(lim.get("per_shape_n_mm") or {}), "": 1.0 / cal.compliance_threshold_mm_n}
    _every_grasp(s, test_rows, limits)
    if s.detection_limit is not None:
        s.detection_limit["fewer_grasps"] = _fewer_grasps(cal, test_rows, sweep_rows or [])
    soft = [r for r in rows if r["deformable"] and r["compliance_mm_n"]]
    if soft:
        s.stiffness_estimate = _stiffness_estimate(soft)
    rigid = [r for r in rows if not r["deformable"]]
    if rigid:
        c = np.array(
            [r["compliance_mm_n"] if r["compliance_mm_n"] is not None else 0.0 for r in rigid]
        )
        s.rigid_compliance_mm_n = {
            "median": float(np.median(c)),
            "p95_abs": float(np.quantile(np.abs(c), 0.95)),
        }
    return s


# ---------------------------------------------------------------------- report
def _order(rows):
    """Completion order varies between pool runs; the report must not."""
    return sorted(
        rows or [],
        key=lambda r: (str(r.get("object_name")), r.get("seed", 0), str(r.get("method"))),
    )


def write_report(run: Path, data: RigidityRunData) -> Path:
    """``summary.json``, the plots and ``report.md`` of a run."""
    test, grip, sweep = _order(data.test), _order(data.grip), _order(data.sweep)
    cal = data.cal
    s = summarise(cal, test, grip, sweep)
    s.wall_time_s = data.wall_s
    write_json(run / "summary.json", json_ready(s.to_json()))  # null, not NaN
    ok = [r for r in test if not r.get("probe_failed")]
    per_shape = {name: getattr(s, name).per_shape for name, _ in CLASSIFIERS}
    plots = rigidity_plots(run, cal, ok, grip, s.sweep, per_shape, SHAPES)
    sections = [
        _header(s, data),
        _accuracy(s),
        _every_grasp_section(s),
        _paper_side_by_side(s, data.probe),
        _confusions(s),
        _per_object(s),
        _estimate_section(s),
        _detection_limit(s, cal),
        _grip_section(s, cal),
        "## Plots\n\n" + "\n".join(f"![{p.stem}]({p.name})" for p in plots),
    ]
    path = write_text(run / "report.md", join_sections(sections))
    print(
        f"  accuracy on held-out objects: paper {pct(s.paper.overall['accuracy'])}, "
        f"stiffness {pct(s.stiffness.overall['accuracy'])}; sharp-edged rigid: paper "
        f"{pct(s.paper.sharp_edged_rigid['accuracy'])}, stiffness "
        f"{pct(s.stiffness.sharp_edged_rigid['accuracy'])}"
    )
    return path


def _mujoco_version() -> str:
    try:
        return importlib.metadata.version("mujoco")
    except importlib.metadata.PackageNotFoundError:
        return "?"


def _header(s: RigiditySummary, data: RigidityRunData) -> str:
    cal, p = data.cal, data.probe
    return (
        f"<!-- slipkit evaluate --task rigidity, {_dt.date.today()}, {platform.machine()}, "
        f"mujoco {_mujoco_version()}, {data.wall_s:.0f} s -->\n"
        "# Rigid or deformable (paper 001, III.B / IV.C)\n\n"
        f"{s.grasps} test grasps ({s.probe_failed} without touch), "
        f"{cal.calibration_grasps} calibration grasps; {data.grasps} grasps per "
        f"object, each with its own seed (sensor gains, noise), mass "
        f"(+-{pct(data.mass_spread)}) and grasp depth (+-{data.depth_jitter_mm:g} mm). "
        "Thresholds maximise the balanced accuracy (mean of the rigid and the deformable "
        "recall) on the calibration grasps.\n\n"
        f"The paper's grasp: close until a proximal sensor > {p.touch_threshold:.1f}, record "
        f"the motor loads, close until {p.firm_threshold:.1f}, record them again. Paper's "
        "rule: deformable when the mean load change of the two fingers exceeds "
        f"**{cal.paper_threshold_n:.1f} N** (chosen on the labelled calibration grasps, "
        "the paper's 'trial-and-error'). Stiffness classifier: the object's compliance "
        "between the fingers from motor load against proximal closing; deformable above "
        f"**{cal.compliance_threshold_mm_n:.3f} mm/N**."
    )


def _acc(c: dict) -> str:
    return f"{pct(c['accuracy'])} ({c['n']})"


def _accuracy(s: RigiditySummary) -> str:
    header = ["classifier", "all", *SHAPES, "sharp-edged rigid (box, brick)"]
    rows = []
    for name, _ in CLASSIFIERS:
        c: ClassifierSummary = getattr(s, name)
        cells = [_acc(c.per_shape[sh]) if sh in c.per_shape else "-" for sh in SHAPES]
        overall = f"**{pct(c.overall['accuracy'])}** ({c.overall['n']})"
        rows.append([name, overall, *cells, _acc(c.sharp_edged_rigid)])
    text = (
        "## Accuracy on the held-out objects\n\n"
        + markdown_table(header, rows)
        + "\n\nGrasps the stiffness classifier left undecided (too few usable samples; "
        f"counted as errors): {s.stiffness.overall.get('undecided', 0)}."
    )
    if s.paper_best_threshold is not None:
        b = s.paper_best_threshold
        text += (
            "\n\nThe paper's rule with its threshold chosen on the test grasps themselves "
            f"({b['threshold_n']:.1f} N) reaches {pct(b['accuracy'])} (balanced)"
            + (": no threshold fixes it." if b["accuracy"] < _FIXABLE_ACCURACY else ".")
        )
    return text


_TARGET_ACCURACY = 0.97


def _met(c: dict) -> bool:
    return bool(c["n"]) and c["accuracy"] >= _TARGET_ACCURACY


def _pct(c: dict) -> str:
    return f"{pct(c['accuracy'])} ({c['n']})" if c["n"] else "- (0)"


def _every_grasp_section(s: RigiditySummary) -> str:
    """Issue 13's check: every grasp counted (undecided and touch failures are errors),
    per stiffness band around the measured detection limit."""
    if not s.all_grasps:
        return ""
    lim = s.detection_limit or {}
    per = ", ".join(
        f"{sh} {num(v, '.1f')} N/mm" if v is not None else f"{sh} beyond the sweep"
        for sh, v in (lim.get("per_shape_n_mm") or {}).items()
    )
    limit = lim.get("limit_n_mm")
    head = (
        "## Every grasp counted, against the detection limit\n\n"
        + (f"Measured detection limit (the sweep's 50% crossing of the stiffness classifier): "
           f"{per}; the lowest **{num(limit, '.1f')} N/mm**. Each deformable test object is "
           "banded against its own shape's limit (a shape without one: the threshold's own "
           f"1 / compliance, {num(lim.get('threshold_limit_n_mm'), '.1f')} N/mm). "
           if lim else "No sweep: the bands use the limit 1 / threshold. ")
        + f"Touch completed in {s.touch['completed']} of {s.touch['grasps']} test grasps "
        f"({s.touch['load_fallback_grasps']} with the load-and-encoder fallback on a finger); "
        f"{s.second_squeezes} grasps were squeezed a second time, slower (the first left the "
        "compliance undecided, or its standard error above the probe's "
        "second_squeeze_stderr_mm_n)"
        + (f"; the probe took {num(s.probe_time_s['median'], '.2f')} s (median, p90 "
           f"{num(s.probe_time_s['p90'], '.2f')} s)" if s.probe_time_s else "")
        + ".\n\n"
    )  # fmt: skip
    bands = [b for b in _BANDS if any(b in v for v in s.by_stiffness_band.values())]
    header = ["classifier", "every grasp", "within the limit", *bands]
    rows = [
        [
            name,
            _pct(s.all_grasps[name]),
            _pct(s.all_grasps[f"{name}_within_limit"]),
            *(_pct(s.by_stiffness_band[name][b]) if b in s.by_stiffness_band[name] else "-"
              for b in bands),
        ]
        for name, _ in CLASSIFIERS
    ]  # fmt: skip
    w = s.all_grasps["stiffness_within_limit"]
    verdict = (
        f"\n\nDone-when (rigid vs deformable >= {pct(_TARGET_ACCURACY)} with undecided and "
        f"touch failures as errors, objects within a factor 2 of the limit included): the "
        f"stiffness classifier reaches {_pct(w)} within the limit: "
        + ("met." if _met(w) else "NOT met.")
    )
    few = lim.get("fewer_grasps")
    if few:
        per_few = ", ".join(
            f"{sh} {num(v, '.1f')} N/mm" if v is not None else f"{sh} beyond the sweep"
            for sh, v in few["per_shape_n_mm"].items()
        )
        verdict += (
            f" The same test grasps against the limits of the sweep's first "
            f"{few['grasps_per_modulus']} grasps per modulus ({per_few}): "
            f"{_pct(few['stiffness_within_limit'])} within them: "
            + ("met." if _met(few["stiffness_within_limit"]) else "NOT met.")
        )
    return head + markdown_table(header, rows) + verdict


def _paper_side_by_side(s: RigiditySummary, probe: RigidityProbeConfig) -> str:
    ps = s.paper.per_shape
    brick = f"{pct(1 - ps['brick']['accuracy'])} of brick grasps" if "brick" in ps else "-"
    round_acc = " / ".join(f"{sh} {pct(ps[sh]['accuracy'])}" for sh in _ROUND if sh in ps)
    table = markdown_table(
        ["finding (paper IV.C)", "paper", "slipkit (the paper's rule, calibrated threshold)"],
        [
            ["rigid sharp-edged toy brick called deformable", "yes", brick],
            ["accurate on spherical and cylindrical objects", "yes", round_acc],
        ],
    )
    curl = s.round_rigid_curl or {}
    g = s.paper_groups or {}
    text = "## The paper's result, side by side\n\n" + table
    if curl and {"sharp_rigid", "round_rigid"} <= set(g):
        text += "\n\n" + _sharp_prose(g) + "\n\n" + _round_prose(s, curl, g, probe)
    return text


def _sharp_prose(g: dict) -> str:
    sharp, rround = g["sharp_rigid"], g["round_rigid"]
    head = (
        f"Rigid sharp-edged objects (boxes, bricks) are called deformable in "
        f"{pct(sharp['called_deformable'])} of their grasps, rigid cylinders and spheres in "
        f"{pct(rround['called_deformable'])}"
    )
    if sharp["called_deformable"] <= rround["called_deformable"]:
        return head + ": the paper's failure on sharp-edged objects is not reproduced here."
    return head + (
        ": the paper's failure is reproduced, with its cause: the fingers do not wrap "
        "the flat faces at first contact and keep curling when the threshold is raised "
        f"(median motor travel {sharp['median_motor_travel_rad']:.2f} rad against "
        f"{rround['median_motor_travel_rad']:.2f} rad on rigid round objects), so the load "
        f"rises as for a soft object (median change {sharp['median_load_change_n']:.0f} N "
        f"against {rround['median_load_change_n']:.0f} N)."
    )


def _round_prose(s: RigiditySummary, curl: dict, g: dict, probe: RigidityProbeConfig) -> str:
    bc = BarometerConfig()
    between = math.exp(-((bc.pitch_mm / 2) ** 2) / (2 * bc.spread_mm**2))
    best = s.paper_best_threshold_round or {}
    lc, lf = curl["median_load_change_curled_n"], curl["median_load_change_not_curled_n"]
    firm = f"{probe.firm_threshold:.1f}"
    text = (
        "Accuracy on round objects (the paper: accurate) is **not** reproduced in this hand. "
        f"In {pct(curl['curled_share'])} of the rigid cylinder and sphere grasps the {firm} "
        "level came only after the motor load passed the distal links' curl load: the contact "
        f"sat between two barometers, each of which then sees {pct(between)} of the load it "
        "would see on top of it, so the fingers curled around the rigid object as well (median "
        "load change "
        + (f"{lc:.0f} N" if lc is not None else "-")
        + " against "
        + (f"{lf:.0f} N" if lf is not None else "-")
        + f" without curling; {firm} never reached in {pct(curl['firm_not_reached_share'])})."
    )
    if "round_deformable" in g:
        text += (
            " Deformable cylinders and spheres are called rigid in "
            f"{pct(1 - g['round_deformable']['called_deformable'])} of their grasps."
        )
    if s.paper_round_rigid_vs_sponge is not None:
        text += (
            " Against sponge-soft round objects only (squeeze stiffness below "
            f"{_SPONGE_N_MM:g} N/mm) and the rigid ones, it is right in "
            f"{pct(s.paper_round_rigid_vs_sponge['accuracy'])} of the grasps: the paper's "
            "objects may have been of that kind."
        )
    return text + (
        " Even with its threshold chosen on the round test grasps themselves the rule "
        f"reaches {pct(best.get('accuracy', math.nan))} (balanced) on them. The {firm} level "
        f"is in this sensor model's units ({bc.counts_per_n:g} counts per newton on a "
        "sensor); the TakkTile's scale is not known, which is the main caveat of this "
        "comparison."
    )


def _matrix_md(c: dict) -> str:
    (tn, fp), (fn, tp) = c["matrix"]
    return markdown_table(
        ["true \\ called", "rigid", "deformable"],
        [["rigid", tn, fp], ["deformable", fn, tp]],
    )


def _confusions(s: RigiditySummary) -> str:
    parts = []
    for name, _ in CLASSIFIERS:
        parts.append(f"### Confusion matrices: {name}")
        for sh, c in getattr(s, name).per_shape.items():
            parts += [f"**{sh}** ({pct(c['accuracy'])})", _matrix_md(c)]
    return "\n\n".join(parts)


def _per_object(s: RigiditySummary) -> str:
    rows = [
        [obj, f"{pct(acc)}", f"{pct(s.stiffness.per_object_accuracy[obj])}"]
        for obj, acc in s.paper.per_object_accuracy.items()
    ]
    return "### Per object (share classified correctly)\n\n" + markdown_table(
        ["object", "paper", "stiffness"], rows
    )


def _estimate_section(s: RigiditySummary) -> str:
    e = s.stiffness_estimate
    if e is None:
        return ""
    rc = s.rigid_compliance_mm_n or {}
    rows = [
        [obj, f"{v['true_n_mm']:.2f}", f"{v['estimate_median_n_mm']:.2f}"]
        for obj, v in e.per_object.items()
    ]
    return (
        "## Continuous stiffness estimate\n\n"
        f"Deformable test grasps with an estimate: {e.grasps} (without: "
        f"{s.deformable_without_estimate}); |relative error| median "
        f"{pct(e.median_abs_rel_error)}, p90 {pct(e.p90_abs_rel_error)} (signed median "
        f"{num(e.median_rel_error, '+.0%')})."
        + (
            f" Rigid objects: compliance median {num(rc.get('median'), '.4f')} mm/N, p95 |c| "
            f"{num(rc.get('p95_abs'), '.4f')} mm/N (the contacts' own softness and the "
            "encoders' noise)."
            if rc
            else " No rigid test objects."
        )
        + "\n\n"
        + markdown_table(["object", "true squeeze stiffness N/mm", "estimate (median) N/mm"], rows)
    )


def _detection_limit(s: RigiditySummary, cal: RigidityCalibration) -> str:
    if not s.sweep:
        return ""
    header = [
        "shape",
        "E kPa",
        "squeeze stiffness N/mm",
        "grasps",
        "paper",
        "stiffness classifier",
        "median compliance mm/N",
    ]
    rows = [
        [
            v["shape"],
            f"{v['youngs_modulus_kpa']:g}",
            f"{v['true_stiffness_n_mm']:.1f}",
            v["grasps"],
            f"{pct(v['paper_called_deformable'])}",
            f"{pct(v['stiffness_called_deformable'])}",
            f"{v['median_compliance_mm_n']:.3f}",
        ]
        for v in s.sweep
    ]
    text = "## Detection limit: share called deformable against stiffness\n\n" + markdown_table(
        header, rows
    )
    lo, hi = _FIT_RANGE_KPA
    outside = [e for e in sorted({v["youngs_modulus_kpa"] for v in s.sweep}) if not lo <= e <= hi]
    if outside:
        text += (
            "\n\nThe reduced model's stiffness law is fitted to the flex reference at "
            f"{lo:g}-{hi:g} kPa; the rows at {', '.join(f'{e:g}' for e in outside)} kPa "
            "extrapolate it."
        )
    p95 = (s.rigid_compliance_mm_n or {}).get("p95_abs", math.nan)
    return text + (
        f"\n\nRigid objects read up to {p95:.3f} mm/N (p95): the contacts' own softness and "
        "the encoders' noise. A deformable object much stiffer than 1 / threshold "
        f"({1.0 / cal.compliance_threshold_mm_n:.1f} N/mm) looks rigid to this hand."
    )


def _grip_section(s: RigiditySummary, cal: RigidityCalibration) -> str:
    if not s.grip_study:
        return ""
    header = [
        "objects",
        "grip",
        "trials",
        "held",
        "mean compression mm",
        "median grip N",
        "mean load N",
    ]
    rows = []
    for k, v in s.grip_study.items():
        cls, method = k.split("|")
        rows.append(
            [
                cls,
                method,
                v.trials,
                f"{pct(v.held)}",
                f"{v.mean_compression_mm:.2f}",
                f"{v.median_grip_n:.2f}",
                f"{v.mean_load_n:.1f}",
            ]
        )
    return (
        "## Grip study: the class in the grip controller\n\n"
        f"Fixed grip: every object held at motor load {cal.grip_loads.fixed_load_n:.1f} N (the least "
        "load that held every calibration object, x margin). Class-aware: objects the "
        f"stiffness classifier calls deformable are held at {cal.grip_loads.deformable_load_n:.1f} N "
        "(the same rule over the deformable calibration objects, which are lighter: "
        "the lower load is calibrated, not assumed). Objects called rigid get the fixed "
        "load under both grips, so the rigid rows differ only where an object was called "
        "deformable. Movement: lift, hold, carry.\n\n" + markdown_table(header, rows)
    )
