"""Summary and report of ``slipkit evaluate --task hold`` (paper 001).

:func:`summarise` turns the trial records (the lines of ``trials.jsonl``) into a
:class:`HoldSummary` (written as ``summary.json``); the report is a list of section
renderers over it, each a heading, its prose (every number in it rendered from the summary
or the configuration) and a :func:`~slipkit.core.report.markdown_table`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.report import join_sections, markdown_table, num, pct
from slipkit.core.runs import write_json, write_text
from slipkit.hand.control.slip_detection import DETECTOR_NAMES
from slipkit.hand.experiments.hold_trial import ORACLE
from slipkit.hand.experiments.records import json_ready
from slipkit.hand.plots import plot_roc, plot_sensor_traces, plot_slip_per_object
from slipkit.hand.sensors.barometer import BarometerConfig
from slipkit.hand.world import HandWorldConfig

__all__ = [
    "HoldRunData",
    "HoldSummary",
    "MethodSummary",
    "summarise",
    "write_report",
    "minimum_table",
]

#: a touch contact closer than this to a sensor lies "on" it (a quarter of the pitch)
_PITCH_MM = BarometerConfig().pitch_mm
_ON_SENSOR_MM = _PITCH_MM / 4
#: the done-when criteria of the issue that asked for this evaluation
_HELD_TARGET = 0.95
_LATENCY_TARGET_MS = 30.0
#: the table order: the paper's detector, at the fixed low T, the others, the oracle
_METHOD_ORDER = (DETECTOR_NAMES[0], f"{DETECTOR_NAMES[0]}(", *DETECTOR_NAMES[1:], ORACLE)
#: the oracle reaction whose held trials are the reachable ones (the paper's tightening)
REACHABLE_METHOD = f"{ORACLE}+paper"
#: the stabiliser driven by the oracle: the stabiliser's bound
STABILISER_BOUND = f"{ORACLE}+minforce"


@dataclass
class HoldRunData:
    """What a run (or a run folder) holds for the report: the configuration the prose
    names, the trial records and the calibration stage's results."""

    rolls_deg: tuple[float, ...]
    disturbances: tuple[str, ...]
    trials: int
    recordings: list[dict] = field(default_factory=list)
    closed: list[dict] = field(default_factory=list)
    squeeze: list[dict] = field(default_factory=list)
    minimum: dict[str, dict] = field(default_factory=dict)
    thresholds: dict[str, float] | None = None
    best: str | None = None
    roc: dict[str, dict] | None = None
    wall_s: float = 0.0
    protocol: str = "objects"

    def roll_group(self, roll: float) -> float:
        """The reported orientation nearest to a trial's roll (drawn rolls are jittered)."""
        return min(self.rolls_deg, key=lambda r: abs(r - roll))


def _med(xs) -> float:
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.median(xs)) if xs else math.nan


def _share(xs) -> float:
    xs = list(xs)
    return (sum(xs) / len(xs)) if xs else math.nan


def _key(r: dict) -> str:
    return f"{r['object_name']}|{r['roll']}|{r['disturbance']}"


def _need(r: dict, minimum: dict) -> dict:
    """The least-holding-grip entry of trial ``r``: its own grasp's (condition and seed)
    where the table has one, else its condition's."""
    return minimum.get(f"{_key(r)}|{r.get('seed')}") or minimum.get(_key(r), {})


@dataclass
class MethodSummary:
    """Headline numbers of one group of closed-loop trials."""

    trials: int
    holdable_trials: int
    held_share_holdable: float
    reachable_trials: int
    held_share_reachable: float
    held_share_all: float
    median_slip_mm: float
    median_slip_held_mm: float
    events: int
    missed_events: int
    median_latency_ms: float
    p90_latency_ms: float
    false_alarms_steady: int
    false_alarms_steady_per_min: float
    false_alarms_motion_per_min: float
    steady_min: float
    motion_min: float
    median_peak_grip_n: float
    median_peak_over_min: float
    median_final_over_min_held: float
    #: a diagnostic: calls far from any labelled slip per minute of hold (grip changes, creep
    #: and wobble included; NaN when the trials predate it)
    calls_without_slip_per_min: float = math.nan


def summarise(rows: list[dict], minimum: dict, reachable: set | None = None) -> MethodSummary:
    """Headline numbers of one group of closed-loop trials. ``reachable``: the (condition,
    seed) pairs in which the oracle-driven reaction held the object."""
    rows = [r for r in rows if not r.get("touch_failed")]
    holdable = [r for r in rows if _need(r, minimum).get("holdable")]
    reach = [r for r in rows if reachable is not None and (_key(r), r["seed"]) in reachable]
    lat = [x for r in rows for x in r["latencies_ms"]]
    found = [x for x in lat if not math.isnan(x)]
    steady_s = sum(r["steady_s"] for r in rows)
    motion_s = sum(r["motion_s"] for r in rows)
    ratios, final_ratios = [], []
    for r in holdable:
        need = _need(r, minimum)["min_grip_n"]
        if need:
            ratios.append(r["peak_grip_n"] / need)
            if r["held"]:
                final_ratios.append(r["final_grip_n"] / need)
    fa_steady = sum(r["false_alarms_steady"] for r in rows)
    return MethodSummary(
        trials=len(rows),
        holdable_trials=len(holdable),
        held_share_holdable=_share(r["held"] for r in holdable),
        reachable_trials=len(reach),
        held_share_reachable=_share(r["held"] for r in reach),
        held_share_all=_share(r["held"] for r in rows),
        median_slip_mm=_med([r["max_slip_mm"] for r in rows]),
        median_slip_held_mm=_med([r["max_slip_mm"] for r in rows if r["held"]]),
        events=len(lat),
        missed_events=len(lat) - len(found),
        median_latency_ms=_med(found),
        p90_latency_ms=float(np.percentile(found, 90)) if found else math.nan,
        false_alarms_steady=fa_steady,
        false_alarms_steady_per_min=fa_steady / max(steady_s / 60, 1e-9),
        false_alarms_motion_per_min=sum(r["false_alarms_motion"] for r in rows)
        / max(motion_s / 60, 1e-9),
        steady_min=steady_s / 60,
        motion_min=motion_s / 60,
        median_peak_grip_n=_med([r["peak_grip_n"] for r in rows]),
        median_peak_over_min=_med(ratios),
        median_final_over_min_held=_med(final_ratios),
        calls_without_slip_per_min=_per_min(rows, "calls_without_slip"),
    )


def _per_min(rows: list[dict], key: str) -> float:
    """``key`` summed over the rows that have it, per minute of their holds."""
    have = [r for r in rows if r.get(key) is not None and r.get("duration_s")]
    minutes = sum(r["duration_s"] for r in have) / 60
    return sum(r[key] for r in have) / minutes if minutes > 0 else math.nan


@dataclass
class BetweenSensors:
    """Latency of the first slip event when touch lay on a sensor vs between two."""

    on_sensor_median_ms: float
    between_median_ms: float
    on_sensor_missed: int
    between_missed: int
    n_on: int
    n_between: int


@dataclass
class HoldSummary:
    """``summary.json`` of the hold evaluation."""

    squeeze_study: list[dict]
    wall_time_s: float
    recordings: int
    closed_loop_trials: int
    thresholds: dict[str, float] | None
    best_detector: str | None
    roc_auc: dict[str, float]
    minimum: dict[str, dict]
    methods: dict[str, MethodSummary]
    by_roll: dict[str, dict[str, MethodSummary]]
    by_object: dict[str, dict[str, MethodSummary]]
    by_disturbance: dict[str, dict[str, MethodSummary]]
    between_sensors: dict[str, BetweenSensors]
    touch: dict[str, Any] = field(default_factory=dict)
    protocol: str = "objects"

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _method_order(m: str) -> tuple:
    head = m.split("+")[0]
    for i, prefix in enumerate(_METHOD_ORDER):
        if (head == prefix or (prefix.endswith("(") and head.startswith(prefix))) and m.endswith(
            "+paper"
        ):
            return (i, m)
    return (len(_METHOD_ORDER), m)


def _between_sensors(rs: list[dict]) -> BetweenSensors:
    on, between = [], []
    for r in rs:
        if not r["latencies_ms"] or r.get("contact_to_sensor_mm") is None:
            continue
        d, lat = r["contact_to_sensor_mm"], r["latencies_ms"][0]
        if isinstance(d, float) and math.isnan(d):
            continue
        (on if d < _ON_SENSOR_MM else between).append(lat)
    return BetweenSensors(
        _med(on),
        _med(between),
        sum(1 for x in on if math.isnan(x)),
        sum(1 for x in between if math.isnan(x)),
        len(on),
        len(between),
    )


def _grouped(by_method, groups, reachable, minimum, key: str) -> dict:
    return {
        m: {
            name: summarise([r for r in rs if r[key] == value], minimum, reachable)
            for name, value in groups(rs)
        }
        for m, rs in by_method.items()
    }


def summarise_run(data: HoldRunData) -> HoldSummary:
    closed = [r for r in data.closed if not r.get("touch_failed")]
    methods = sorted({r["method"] for r in closed}, key=_method_order)
    by_method = {m: [r for r in closed if r["method"] == m] for m in methods}
    reachable = {
        (_key(r), r["seed"]) for r in closed if r["method"] == REACHABLE_METHOD and r["held"]
    }
    mn = data.minimum
    group = "shape" if data.protocol == "general" else "object_name"
    return HoldSummary(
        squeeze_study=[
            {k: r.get(k) for k in ("level", "median_grip_n", "max_slip_mm", "held")}
            for r in data.squeeze
        ],
        wall_time_s=data.wall_s,
        recordings=len(data.recordings),
        closed_loop_trials=len(closed),
        thresholds=data.thresholds,
        best_detector=data.best,
        roc_auc={k: v["auc"] for k, v in (data.roc or {}).items()},
        minimum=mn,
        methods={m: summarise(rs, mn, reachable) for m, rs in by_method.items()},
        by_roll={
            m: {
                f"{v:g}": summarise(
                    [r for r in rs if data.roll_group(r["roll"]) == v], mn, reachable
                )
                for v in data.rolls_deg
            }
            for m, rs in by_method.items()
        },
        by_object=_grouped(
            by_method,
            lambda rs: [(o, o) for o in sorted({r.get(group, "") for r in rs})],
            reachable,
            mn,
            group,
        ),
        by_disturbance=_grouped(
            by_method, lambda rs: [(d, d) for d in data.disturbances], reachable, mn, "disturbance"
        ),
        between_sensors={m: _between_sensors(rs) for m, rs in by_method.items()},
        touch=touch_summary(data.closed),
        protocol=data.protocol,
    )


def touch_summary(closed: list[dict]) -> dict[str, Any]:
    """Touch over the closed-loop grasps (one per condition and seed: every method of a
    trial starts from the same touch): grasps, the share whose touch completed, and how
    many grasps each rule completed (pressure: the paper's rule on both fingers, load: the
    fallback on both, mixed)."""
    grasps: dict[tuple, dict] = {}
    for r in closed:
        grasps.setdefault((_key(r), r["seed"]), r)
    rules = [
        r.get("touch_rule", "failed" if r.get("touch_failed") else "pressure")
        for r in grasps.values()
    ]
    counts = {k: rules.count(k) for k in ("pressure", "load", "mixed", "failed")}
    n = len(rules)
    return {"grasps": n, "completed_share": (n - counts["failed"]) / n if n else None, **counts}


def _condition(r: dict) -> tuple:
    return (r["object_name"], r["roll"], r["disturbance"])


def minimum_table(recs: list[dict], held_slip_mm: float, by_seed: bool = False) -> dict[str, dict]:
    """Per condition: the least fixed squeeze (and its grip force) that held the object;
    ``by_seed``: per condition and seed (one grasp of one object: the recordings of each
    level share the seed of the closed-loop trial they are the reference of)."""
    table: dict[str, dict] = {}
    by: dict[tuple, list[dict]] = {}
    for r in recs:
        if not r.get("ramp"):
            by.setdefault(_condition(r) + ((r["seed"],) if by_seed else ()), []).append(r)
    for cond, rows in by.items():
        rows.sort(key=lambda r: r["level"])
        kept = [r for r in rows if r["held"]]
        # what no grip prevents (an edge contact letting the object pivot, the grasp settling)
        floor = min((r["max_slip_mm"] for r in kept), default=0.0)
        holding = [r for r in kept if r["max_slip_mm"] < floor + held_slip_mm]
        key = "|".join(str(c) for c in cond)
        table[key] = {
            "holdable": bool(holding),
            "unavoidable_slip_mm": floor,
            "min_level_rad": holding[0]["level"] if holding else None,
            "min_grip_n": holding[0]["median_grip_n"] if holding else None,
            "slip_by_level_mm": {f"{r['level']:g}": r["max_slip_mm"] for r in rows},
            "held_by_level": {f"{r['level']:g}": r["held"] for r in rows},
            "grip_by_level_n": {f"{r['level']:g}": r["median_grip_n"] for r in rows},
        }
    return table


# ---------------------------------------------------------------------- report
def _plots(run: Path, data: HoldRunData, closed: list[dict]) -> list[Path]:
    plots = []
    roc = data.roc
    if roc and all("fpr" in v for v in roc.values()):
        plots.append(plot_roc(roc, run / "roc.png"))
    elif (run / "roc.png").exists():
        plots.append(run / "roc.png")
    if closed:
        plots.append(plot_slip_per_object(closed, run / "slip_per_object.png"))
        traced = [r for r in closed if "trace" in r]
        traced.sort(key=lambda r: (r["object_name"], _method_order(r["method"])))
        pick = [
            r for r in traced if r["object_name"] == (traced[0]["object_name"] if traced else "")
        ]
        if pick:
            plots.append(plot_sensor_traces(pick, run / "sensor_traces.png"))
        elif (run / "sensor_traces.png").exists():
            plots.append(run / "sensor_traces.png")
    return plots


def write_report(run: Path, data: HoldRunData) -> Path:
    """``summary.json``, the plots and ``report.md`` of a run."""
    s = summarise_run(data)
    write_json(run / "summary.json", json_ready(s.to_json()))  # null, not NaN
    closed = [r for r in data.closed if not r.get("touch_failed")]
    plots = _plots(run, data, closed)
    sections = [
        _intro(s, data),
        _side_by_side(s),
        _orientation(s, data),
        _per_object(s),
        _per_disturbance(s, data),
        _squeeze_study(data.squeeze),
        _squeeze_by_level(s.minimum),
        _between_section(s),
        _minimum_section(s.minimum),
        _done_when(s),
        _general_done_when(s),
        "## Plots\n\n" + "\n".join(f"![{p.stem}]({p.name})" for p in plots) if plots else "",
        _videos(run),
    ]
    write_text(run / "report.md", join_sections(sections))
    print(f"  report: {run / 'report.md'}")
    return run / "report.md"


def _videos(run: Path) -> str:
    """The trial videos of ``hold_media.write_hold_videos``, if the run made them."""
    videos = sorted((run / "videos").glob("*.mp4"))
    if not videos:
        return ""
    rows = [f'- {v.stem}: <video src="videos/{v.name}" controls width="400"></video> '
            f"[mp4](videos/{v.name})" for v in videos]  # fmt: skip
    return (
        "## Trial videos\n\nThe first closed-loop trial of every method: the hand and the "
        "object, and the barometers of the three fingers (proximal link at the top; colour 0 "
        "to the trial's highest value).\n\n" + "\n".join(rows)
    )


def _intro(s: HoldSummary, data: HoldRunData) -> str:
    return (
        "# Hold evaluation (paper 001): touch, slip detection, grip stabilisation\n\n"
        + (
            "Protocol **general**: the detectors are trained and calibrated on draws of the "
            "object and disturbance distribution with training seeds (`slipkit.hand."
            "distribution`) and evaluated on conditions never used in training.\n\n"
            if data.protocol == "general"
            else "Protocol **objects**: trained, calibrated and evaluated on the same objects.\n\n"
        )
        + f"{s.recordings} open-loop recordings and {s.closed_loop_trials} closed-loop trials "
        f"in {data.wall_s:.0f} s. Hand orientations (roll about the grasp axis, 0 = fingers "
        f"down): {', '.join(f'{r:g}' for r in data.rolls_deg)} deg; disturbances: "
        f"{', '.join(data.disturbances)}; {data.trials} trial(s) per condition and method.\n\n"
        "Detector thresholds were calibrated on the training recordings (lowest value with no "
        "false alarm in a steady hold; 'threshold(T=...)' is the paper's detector at a fixed, "
        "uncalibrated low T): "
        + ", ".join(f"{k} {v:.3g}" for k, v in (s.thresholds or {}).items())
        + ". ROC AUC on the held-out recordings: "
        + ", ".join(f"{k} {v:.3f}" for k, v in s.roc_auc.items())
        + f". Best (pattern, learned or mlp, by AUC): **{s.best_detector}**."
    )


_SIDE_HEADER = (
    "method",
    "trials",
    "held (reachable trials)",
    "held (holdable trials)",
    "held (all)",
    "median slip mm",
    "latency ms median / p90",
    "missed events",
    "false alarms, steady holds",
    "false alarms/min, arm motion",
    "median peak grip N",
    "peak / minimum needed",
    "final / minimum (held)",
)


def _side_row(m: str, v: MethodSummary) -> list[str]:
    return [
        m,
        str(v.trials),
        f"{pct(v.held_share_reachable)} ({v.reachable_trials})",
        f"{pct(v.held_share_holdable)} ({v.holdable_trials})",
        pct(v.held_share_all),
        num(v.median_slip_mm),
        f"{num(v.median_latency_ms, '.0f')} / {num(v.p90_latency_ms, '.0f')}",
        f"{v.missed_events}/{v.events}",
        f"{v.false_alarms_steady} ({num(v.false_alarms_steady_per_min, '.2f')}/min)",
        num(v.false_alarms_motion_per_min, ".2f"),
        num(v.median_peak_grip_n, ".2f"),
        num(v.median_peak_over_min, ".2f"),
        num(v.median_final_over_min_held, ".2f"),
    ]


def _side_by_side(s: HoldSummary) -> str:
    label = HandWorldConfig().slip_label_mm_s
    return (
        "## Side by side\n\n"
        "'Holdable': some fixed grip in the recordings held the object in that trial's own "
        "grasp. "
        "'Reachable': the same trial (condition and seed) was held by the oracle reaction, the "
        "true slip label without delay driving the paper's tightening: the hand's motors, "
        "reacting from a touch grip, can physically catch the object there. Latency: from the "
        f"true slip onset (object speed in the hand > {label:g} mm/s) to the first alarm. Peak "
        "/ minimum: the trial's peak grip force over the least fixed grip force that held the "
        "object in that trial's own grasp (the same seed, mass and grasp depth); final: the "
        "grip force at the end of a held trial over the same minimum.\n\n"
        + markdown_table(_SIDE_HEADER, [_side_row(m, v) for m, v in s.methods.items()])
    )


def _held_latency_missed(v: MethodSummary) -> str:
    return (
        f"{pct(v.held_share_reachable)} / {num(v.median_latency_ms, '.0f')} / "
        f"{v.missed_events}/{v.events}"
    )


def _orientation(s: HoldSummary, data: HoldRunData) -> str:
    header = ["method", *(f"roll {r:g}: held / latency ms / missed" for r in data.rolls_deg)]
    rows = [[m, *(_held_latency_missed(v) for v in per.values())] for m, per in s.by_roll.items()]
    return "## Orientation (the paper: the threshold method depends on it)\n\n" + markdown_table(
        header, rows
    )


def _per_object(s: HoldSummary) -> str:
    objs = sorted({o for per in s.by_object.values() for o in per})
    header = ["method", *(f"{o}: held / median slip mm / latency ms" for o in objs)]

    def cell(per: dict, o: str) -> str:
        if o not in per:
            return "-"
        v = per[o]
        return (
            f"{pct(v.held_share_reachable)} / {num(v.median_slip_mm)} / "
            f"{num(v.median_latency_ms, '.0f')}"
        )

    rows = [[m, *(cell(per, o) for o in objs)] for m, per in s.by_object.items()]
    return "## Per object\n\n" + markdown_table(header, rows)


def _per_disturbance(s: HoldSummary, data: HoldRunData) -> str:
    header = ["method", *(f"{d}: held / latency ms / missed" for d in data.disturbances)]
    rows = [
        [m, *(_held_latency_missed(v) for v in per.values())] for m, per in s.by_disturbance.items()
    ]
    return "## Per disturbance\n\n" + markdown_table(header, rows)


def _squeeze_study(squeeze: list[dict]) -> str:
    head = "## Tightening a rigid sphere held further out (the paper: it is pushed out)"
    if not squeeze:
        return head
    rows = []
    for r in squeeze:
        if r.get("touch_failed"):
            rows.append([f"{r['level']:g}", "-", "-", "touch failed"])
            continue
        rows.append(
            [
                f"{r['level']:g}",
                f"{r['median_grip_n']:.2f}",
                f"{r['max_slip_mm']:.1f}",
                "yes" if r["held"] else "no (lost)",
            ]
        )
    return (
        f"{head}\n\nThe sphere held further out ({squeeze[0]['object_name']}), fingers "
        "horizontal, gravity; one recording per fixed squeeze. A loss here is not the "
        "paper's squeeze-out: at this depth the contacts draw the sphere in or hold it (the "
        "physics suite's squeeze-out law, `slipkit evaluate --task physics`; a real "
        "squeeze-out needs a fingertip grasp, about 115 mm from the palm for this sphere), "
        "so a lost sphere fell under gravity. The paper's squeeze-out is not reproduced by "
        "this protocol.\n\n"
        + markdown_table(["squeeze rad", "grip force N", "largest slip mm", "kept"], rows)
    )


def _grows(v: dict, levels: list[str], slips: list) -> str:
    if not v["holdable"]:
        return "-"
    i0 = levels.index(f"{v['min_level_rad']:g}")
    after = [x for x in slips[i0:] if x is not None]
    return f"+{max(after) - after[0]:.1f} mm" if after and max(after) - after[0] > 1.0 else "no"


def _squeeze_by_level(minimum: dict) -> str:
    levels = sorted({lv for v in minimum.values() for lv in v["slip_by_level_mm"]}, key=float)
    rows = []
    for key, v in sorted(minimum.items()):
        o, r, d, *seed = key.split("|")
        slips = [v["slip_by_level_mm"].get(lv) for lv in levels]
        held = [v["held_by_level"].get(lv) for lv in levels]
        cells = [
            ("lost" if h is False else num(x)) if x is not None else "-"
            for x, h in zip(slips, held, strict=True)
        ]
        rows.append([o, f"{float(r):g}", d, *seed, *cells, _grows(v, levels, slips)])
    header = ["object", "roll", "disturbance", *_seed_column(minimum)]
    header += [f"{lv} rad" for lv in levels]
    return (
        "Recordings: the largest slip (mm) under each fixed squeeze. A row whose slip grows "
        "again at the larger squezes is an object that tightening pushes out rather than "
        "secures.\n\n" + markdown_table([*header, "grows past the minimum"], rows)
    )


def _between_section(s: HoldSummary) -> str:
    rows = [
        [
            m,
            f"{num(b.on_sensor_median_ms, '.0f')} ({b.on_sensor_missed}/{b.n_on})",
            f"{num(b.between_median_ms, '.0f')} ({b.between_missed}/{b.n_between})",
        ]
        for m, b in s.between_sensors.items()
    ]
    header = (
        "method",
        "on a sensor: median ms (missed / n)",
        "between sensors: median ms (missed / n)",
    )
    return (
        "## Contact between two sensors (the paper: slow reaction)\n\n"
        "First slip event of each trial, split by the distance from the touch contact to the "
        f"nearest proximal sensor (pitch {_PITCH_MM:g} mm; 'between' = more than "
        f"{_ON_SENSOR_MM:g} mm, a quarter pitch).\n\n" + markdown_table(header, rows)
    )


def _minimum_section(minimum: dict) -> str:
    rows = []
    for key, v in sorted(minimum.items()):
        o, r, d, *seed = key.split("|")
        rows.append(
            [
                o,
                f"{float(r):g}",
                d,
                *seed,
                "yes" if v["holdable"] else "no",
                num(v["min_level_rad"], ".2f"),
                num(v["min_grip_n"], ".2f"),
            ]
        )
    header = (
        "object",
        "roll",
        "disturbance",
        *_seed_column(minimum),
        "holdable",
        "least squeeze rad",
        "its grip force N",
    )
    return "## Minimum grip per condition (recordings)\n\n" + markdown_table(header, rows)


def _seed_column(minimum: dict) -> list[str]:
    """The trial-seed column of a table per condition and seed (none per condition)."""
    return ["trial seed"] if any(k.count("|") == 3 for k in minimum) else []


#: issue 13's targets on unseen objects and disturbances
_GENERAL_HELD = 0.95
_GENERAL_LATENCY_MS = 20.0
_GENERAL_FINAL_RATIO = 1.3


def _general_line(m: str, v: MethodSummary) -> str:
    checks = [
        (
            v.held_share_reachable >= _GENERAL_HELD,
            f"held {pct(v.held_share_reachable)} of the {v.reachable_trials} oracle-held trials "
            f"(>= {_GENERAL_HELD:.0%})",
        ),
        (
            v.median_latency_ms <= _GENERAL_LATENCY_MS,
            f"median latency {num(v.median_latency_ms, '.0f')} ms (<= {_GENERAL_LATENCY_MS:g})",
        ),
        (
            v.false_alarms_steady == 0 and v.false_alarms_motion_per_min == 0,
            f"false alarms {v.false_alarms_steady} in {v.steady_min:.1f} min of steady holds, "
            f"{num(v.false_alarms_motion_per_min, '.1f')}/min in arm motion (none)",
        ),
        (
            v.median_final_over_min_held <= _GENERAL_FINAL_RATIO,
            f"final grip {num(v.median_final_over_min_held, '.2f')}x the least holding grip "
            f"(median of held trials; <= {_GENERAL_FINAL_RATIO:g})",
        ),
    ]
    met = sum(ok for ok, _ in checks)
    body = "; ".join(f"{text} {'met' if ok else 'NOT met'}" for ok, text in checks)
    diag = (
        f" Diagnostic: {num(v.calls_without_slip_per_min, '.1f')} calls per minute of hold far "
        "from any labelled slip (grip changes, creep and wobble included)."
    )
    return f"- {m} ({met}/{len(checks)} met): {body}.{diag}"


def _general_done_when(s: HoldSummary) -> str:
    """Issue 13's done-when on the evaluated (unseen) conditions, with touch completion."""
    t = s.touch
    share = t.get("completed_share")
    touch = (
        f"Touch completed in {pct(share)} of {t.get('grasps', 0)} grasps (target 100%): the "
        f"paper's pressure rule on both fingers in {t.get('pressure', 0)}, the load-and-encoder "
        f"fallback on both in {t.get('load', 0)}, one of each in {t.get('mixed', 0)}, failed in "
        f"{t.get('failed', 0)}."
    )
    methods = [m for m in s.methods if not m.startswith(ORACLE)]
    return (
        "## Generalisation check (issue 13: unseen objects and disturbances)\n\n"
        + ("Protocol general: detectors trained and calibrated on training draws only; "
           "these trials are evaluation draws or the user's objects. " if s.protocol == "general"
           else "Protocol objects: trained and evaluated on the same objects (optimistic). ")
        + touch + "\n\n" + "\n".join(_general_line(m, s.methods[m]) for m in methods)
        + _bound_line(s)
    )  # fmt: skip


def _bound_line(s: HoldSummary) -> str:
    """The stabiliser's own bound: the same stabiliser driven by the true slip label."""
    v = s.methods.get(STABILISER_BOUND)
    if v is None:
        return ""
    return (
        f"\n\nThe stabiliser's bound ({STABILISER_BOUND}: the same stabiliser driven by the "
        f"true slip label, no delay; a bound, not a method): held "
        f"{pct(v.held_share_reachable)} of the {v.reachable_trials} oracle-held trials, final "
        f"grip {num(v.median_final_over_min_held, '.2f')}x the least holding grip (target <= "
        f"{_GENERAL_FINAL_RATIO:g}). What the learned method's final grip has above it comes "
        "from its calls; what this has above the target, from the stabiliser itself."
    )


def _done_when(s: HoldSummary) -> str:
    best = s.best_detector
    cand = [m for m in s.methods if best and m.startswith(best)]
    lines = []
    for m in ["threshold+paper", *[k for k in s.methods if k.startswith("threshold(")], *cand]:
        if m not in s.methods:
            continue
        v = s.methods[m]
        ok_hold = v.held_share_reachable >= _HELD_TARGET
        ok_lat = v.median_latency_ms <= _LATENCY_TARGET_MS
        ok_fa = v.false_alarms_steady == 0
        lines.append(
            f"- {m}: held {pct(v.held_share_reachable)} of reachable trials "
            f"({pct(v.held_share_holdable)} of fixed-grip holdable ones) "
            f"({'meets' if ok_hold else 'misses'} >= {_HELD_TARGET:.0%}), median latency "
            f"{num(v.median_latency_ms, '.0f')} ms ({'meets' if ok_lat else 'misses'} <= "
            f"{_LATENCY_TARGET_MS:g} ms), {v.false_alarms_steady} false alarms in "
            f"{v.steady_min:.1f} min of steady holds ({'meets' if ok_fa else 'misses'} none)."
        )
    return "## Done-when check\n\n" + "\n".join(lines)
