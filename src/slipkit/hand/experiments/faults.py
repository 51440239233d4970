"""The hand's fault evaluation: the hold loops under every injected fault, on the same trials.

Each :class:`~slipkit.core.faults.FaultCase` is a set of injected faults (:mod:`slipkit.core.faults`) put
into the world config; the first has none (the fault-free run). Every case runs every
method (a slip detector with a grip rule, at the detector's default threshold) on the same
closed-loop trials (object x orientation x disturbance x seed) of the hold evaluation,
behind the safety supervisor. Per case and method: held, drops (the object lost), new
drops (of trials the fault-free run held), controller exceptions (caught by the supervisor) and the supervisor's fault events.
Resumable: each trial's row goes to ``trials.jsonl`` as it finishes.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError, load_mapping, param, validate
from slipkit.core.executor import make_executor
from slipkit.core.faults import FaultCase, FaultSpec, fault_label
from slipkit.core.progress import progress as progress_bar
from slipkit.core.report import markdown_table
from slipkit.core.runs import TrialLog, write_json, write_text
from slipkit.hand.control.grip import GRIP_NAMES
from slipkit.hand.control.slip_detection import DETECTOR_NAMES, LEARNED_DETECTORS, LogisticModel
from slipkit.hand.control.supervisor import HandGuardConfig
from slipkit.hand.experiments.hold_trial import ORACLE, ClosedLoopSpec, RecordingSpec, run_trial
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS, HandObjectSpec

__all__ = ["HandFaultsConfig", "default_hand_cases", "evaluate_hand_faults"]

_MINFORCE = "minforce"
#: touch and settling take about 0.5 s of episode time; the arm's movement follows
_IN_HOLD_S = 1.0


def default_hand_cases() -> tuple[FaultCase, ...]:
    """The fault-free run, then one case per kind of fault, during the lift and hold."""
    t = _IN_HOLD_S
    f = FaultSpec
    c = FaultCase
    return (
        c("none"),
        c("dead finger 0", (f("dead", group=0, start_s=t),)),
        c("dead finger 2", (f("dead", group=2, start_s=t),)),
        c("10% dead sensors", (f("dead", fraction=0.1),)),
        c(
            "NaN sensor burst 40 ms",
            (f("nan", group=0, fraction=1 / 9, start_s=t, duration_s=0.04),),
        ),
        c("NaN frame burst 40 ms", (f("nan", start_s=t, duration_s=0.04),)),
        c("stuck sensors", (f("stuck", fraction=0.3, start_s=t),)),
        c("saturated sensors", (f("saturated", fraction=0.1, start_s=t),)),
        c("sensing stall 100 ms", (f("stall", start_s=t, duration_s=0.1),)),
        c("20% dropped frames", (f("drop_frames", probability=0.2),)),
        c("latency spike +50 ms", (f("latency", start_s=t, duration_s=1.0, latency_s=0.05),)),
        c("30% command loss", (f("command_loss", probability=0.3),)),
    )


@dataclass(frozen=True)
class HandFaultsConfig:
    """The hand's fault evaluation."""

    objects: tuple[HandObjectSpec, ...] = param(DEFAULT_HAND_OBJECTS, doc="The objects.")
    rolls_deg: tuple[float, ...] = param(
        (0.0, 90.0), unit="deg", ge=-180.0, le=180.0, doc="Hand orientations."
    )
    disturbances: tuple[str, ...] = param(("gravity",), doc="gravity and/or pull.")
    trials: int = param(2, ge=1, le=1000, doc="Trials per object, orientation and disturbance.")
    detectors: tuple[str, ...] = param(
        ("threshold", "pattern"), doc="Slip detectors (default thresholds; not the learned ones)."
    )
    grips: tuple[str, ...] = param(
        ("paper", "minforce"), doc="The grip rule of each detector (same length)."
    )
    cases: tuple[FaultCase, ...] = param(default_hand_cases(), doc="The fault cases.")
    supervisor: HandGuardConfig = param(HandGuardConfig(), doc="The safety supervisor.")
    seed: int = param(0, ge=0, le=2**31 - 1, doc="Base seed.")
    learned_from: str = param(
        "",
        doc="A hold evaluation's run folder (or its copy under docs/hold_evaluation): the "
        "suite adds that run's best detector (summary.json's best_detector; a trained one from "
        "<name>_detector.json) at its calibrated threshold, with the minimal-force stabiliser: "
        "the hold evaluation's own loop. Empty: only the loops of detectors and grips.",
    )

    def __post_init__(self) -> None:
        validate(self)
        plain = [d for d in DETECTOR_NAMES if d not in LEARNED_DETECTORS]
        if not self.detectors or any(d not in plain for d in self.detectors):
            raise ConfigError(f"detectors = {list(self.detectors)!r}: allowed {', '.join(plain)}")
        if len(self.grips) != len(self.detectors) or any(g not in GRIP_NAMES for g in self.grips):
            raise ConfigError(
                f"grips = {list(self.grips)!r}: one of {', '.join(GRIP_NAMES)} per detector"
            )
        if not self.disturbances or any(d not in ("gravity", "pull") for d in self.disturbances):
            raise ConfigError(f"disturbances = {list(self.disturbances)!r}: allowed gravity, pull")
        names = [c.name for c in self.cases]
        if not self.cases or len(set(names)) != len(names) or not self.objects:
            raise ConfigError("cases and objects must be non-empty; case names distinct")

    def quick(self) -> HandFaultsConfig:
        return dataclasses.replace(self, rolls_deg=(90.0,), trials=1)

    def check(self) -> None:
        """Before the run: the hold run of ``learned_from`` holds a usable detector."""
        if self.learned_from:
            learned_loop(self.learned_from)


def learned_loop(folder: str | Path) -> tuple[str, float, LogisticModel | None]:
    """The best detector of the hold run in ``folder``: its name, calibrated threshold and
    trained model (None for a detector that is not learned)."""
    root = Path(folder)
    doc = load_mapping(root / "summary.json")
    best, thresholds = doc.get("best_detector"), doc.get("thresholds")
    where = f"{root / 'summary.json'}"
    if best not in DETECTOR_NAMES:
        raise ConfigError(f"{where}: best_detector = {best!r} is not one of {DETECTOR_NAMES}")
    threshold = thresholds.get(best) if isinstance(thresholds, dict) else None
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float)):
        raise ConfigError(f"{where}: thresholds[{best!r}] = {threshold!r} is not a number")
    if not math.isfinite(threshold):
        raise ConfigError(f"{where}: thresholds[{best!r}] = {threshold!r} is not finite")
    if best not in LEARNED_DETECTORS:
        return best, float(threshold), None
    path = root / f"{best}_detector.json"
    try:
        model = LogisticModel.from_json(path)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ConfigError(f"{path}: not a trained detector ({type(err).__name__})") from None
    return best, float(threshold), model


def _loops(cfg: HandFaultsConfig) -> list[tuple[str, str, float | None, Any]]:
    """(detector, grip, threshold, model) of every hold loop evaluated."""
    loops: list[tuple[str, str, float | None, Any]] = [
        (det, grip, None, None) for det, grip in zip(cfg.detectors, cfg.grips, strict=True)
    ]
    if cfg.learned_from:
        best, threshold, model = learned_loop(cfg.learned_from)
        loops.append((best, _MINFORCE, threshold, model))
    return loops


def _specs(cfg: HandFaultsConfig) -> list[ClosedLoopSpec]:
    """The closed-loop trials of one case (the same for every case)."""
    out = []
    loops = _loops(cfg)
    for obj in cfg.objects:
        for roll in cfg.rolls_deg:
            for dist in cfg.disturbances:
                for k in range(cfg.trials):
                    for det, grip, threshold, model in loops:
                        out.append(
                            ClosedLoopSpec(
                                obj, obj.name, roll, dist, cfg.seed + 7 + 101 * k,
                                mass_spread=0.15, depth_jitter_mm=5.5,
                                supervisor=cfg.supervisor,
                                detector=det, grip=grip, method=f"{det}+{grip}",
                                threshold=threshold, model=model,
                            )
                        )  # fmt: skip
    return out


def _identity(spec) -> dict[str, Any]:
    """What a trial's row must show to be the row of ``spec`` (a resumed run's check)."""
    return {
        "method": getattr(spec, "method", None),
        "object_name": spec.object_name,
        "roll": spec.roll,
        "seed": spec.seed,
    }


def _row(key: str, case: str, result) -> dict[str, Any]:
    held = bool(result.metrics.held) if result.metrics is not None else False
    return {
        "key": key,
        "case": case,
        **_identity(result.spec),
        "touch_failed": result.touch_failed,
        "held": held,
        "max_slip_mm": result.metrics.max_slip_mm if result.metrics is not None else None,
        "faults": list(result.faults),
    }


def _summary(rows: list[dict], baseline: list[dict]) -> dict[str, Any]:
    """One case and method; ``new_drops``: drops of trials that the fault-free run
    (``baseline``, the same trials in the same order) held (the fault-caused drops)."""
    reasons = collections.Counter(f for r in rows for f in r["faults"])
    return {
        "trials": len(rows),
        "held": sum(r["held"] for r in rows) / len(rows) if rows else float("nan"),
        "drops": sum(not r["held"] for r in rows),
        "new_drops": sum(
            (not r["held"]) and b["held"] for r, b in zip(rows, baseline, strict=True)
        ),
        "exceptions": sum(" raised " in f for r in rows for f in r["faults"]),
        "fault_events": sum(reasons.values()),
        "top_fault": reasons.most_common(1)[0][0] if reasons else "",
    }


def _run(ex, log: TrialLog, tasks: list[tuple], label: str, row, progress) -> None:
    """The ``(key, case, spec)`` tasks not in ``log`` yet (or whose row is another trial's:
    dropped and run again); ``row(key, case, result)``."""

    def finished(key: str, spec) -> bool:
        row = log.get(key)
        return row is not None and all(row.get(k) == v for k, v in _identity(spec).items())

    log.discard([t[0] for t in tasks if not finished(t[0], t[2])])
    todo = [t for t in tasks if t[0] not in log]
    if len(todo) < len(tasks):
        progress(f"[faults] hand: {label}: resuming, {len(tasks) - len(todo)} trials already done")
    with progress_bar(
        len(tasks), f"[faults] hand: {label}", len(tasks) - len(todo), "trials"
    ) as bar:
        for j, result in ex.imap_unordered(run_trial, [t[2] for t in todo]):
            log.append(row(todo[j][0], todo[j][1], result))
            bar.update()


# ---------------------------------------------------------------------- drops without a fault
#: the fixed squeezes (rad beyond touch) tried on a trial that drops without a fault
DIAGNOSIS_LEVELS_RAD = (0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0)
#: slip speeds above this count as sliding in the diagnosis, mm/s
_SLIDING_MM_S = 5.0


def _diagnosis_tasks(cfg: HandFaultsConfig, base: list, dropped: list[int]) -> list[tuple]:
    """Per fault-free drop (trial ``i`` of ``base``): the same trial again with its trace,
    with the oracle (the true slip, no delay) driving the paper's grip rule, and at fixed
    squeezes (the open loop: what grip holds it at all)."""
    tasks = []
    for i in dropped:
        s = base[i]
        tasks.append((f"diagnosis/{i}/trace", "diagnosis", dataclasses.replace(s, record=True)))
        oracle = dataclasses.replace(s, detector=ORACLE, grip="paper", method=f"{ORACLE}+paper")
        tasks.append((f"diagnosis/{i}/oracle", "diagnosis", oracle))
        for lv in DIAGNOSIS_LEVELS_RAD:
            fixed = RecordingSpec(
                s.object, s.object_name, s.roll, s.disturbance, s.seed,
                mass_spread=s.mass_spread, depth_jitter_mm=s.depth_jitter_mm,
                supervisor=s.supervisor, level=lv,
            )  # fmt: skip
            tasks.append((f"diagnosis/{i}/level/{lv:g}", "diagnosis", fixed))
    return tasks


def _diagnosis_row(key: str, case: str, result) -> dict[str, Any]:
    """A diagnosis trial's row; the traced one adds what the supervisor could see: the
    grasping fingers' summed pressure and the motor loads, still (before the arm moves)
    and while the object slides."""
    m = result.metrics
    row = {
        "key": key,
        "case": case,
        **_identity(result.spec),
        "held": bool(m.held) if m is not None else False,
        "max_slip_mm": m.max_slip_mm if m is not None else None,
        "faults": list(result.faults),
    }
    tr = result.trace
    if tr is not None:
        fingers = list(result.spec.supervisor.fingers if result.spec.supervisor else (0, 2))
        pressure = tr["pressure"].astype(float)[:, fingers].sum(axis=(1, 2))
        load = tr["motor_load"].astype(float)[:, fingers].mean(axis=1)
        moving = tr["moving"] > 0.5
        still = ~np.maximum.accumulate(moving) if len(moving) else moving
        sliding = tr["speed"] > _SLIDING_MM_S
        for name, x in (("pressure_counts", pressure), ("motor_load_n", load)):
            for part, mask in (("still", still), ("sliding", sliding)):
                row[f"{name}_{part}"] = float(np.mean(x[mask])) if mask.any() else None
        row["alarm_frames"] = int(np.sum(tr["det"] > 0.5))
        row["sliding_frames"] = int(np.sum(sliding))
    return row


def _diagnoses(cfg: HandFaultsConfig, base: list, rows: dict[str, dict]) -> list[dict]:
    """The fault-free drops, each with its diagnosis (see :func:`_diagnosis_tasks`)."""
    out = []
    for key, r in rows.items():
        if not key.startswith("diagnosis/") or not key.endswith("/trace"):
            continue
        i = int(key.split("/")[1])
        held = [lv for lv in DIAGNOSIS_LEVELS_RAD if rows[f"diagnosis/{i}/level/{lv:g}"]["held"]]
        s = base[i]
        out.append(
            {
                "trial": i,
                "method": s.method,
                "object_name": s.object_name,
                "roll": s.roll,
                "seed": s.seed,
                "least_holding_squeeze_rad": held[0] if held else None,
                "supervisor_tighten_rad": cfg.supervisor.tighten_rad,
                "oracle_paper_held": rows[f"diagnosis/{i}/oracle"]["held"],
                **{k: v for k, v in r.items() if k not in ("key", "case", "held", *_identity(s))},
            }
        )
    return out


def _diagnosis_table(diag: list[dict]) -> str:
    header = ["method", "object", "roll", "seed", "supervisor events", "alarm frames",
              "least fixed squeeze that holds", "supervisor's tightening", "oracle + paper",
              "pressure still / sliding", "motor load still / sliding"]  # fmt: skip

    def pair(d: dict, name: str, fmt: str) -> str:
        a, b = d[f"{name}_still"], d[f"{name}_sliding"]
        return " / ".join("-" if x is None else format(x, fmt) for x in (a, b))

    rows = [
        [
            d["method"], d["object_name"], f"{d['roll']:g}", d["seed"], len(d["faults"]),
            f"{d['alarm_frames']} of {d['sliding_frames']} sliding",
            "none" if d["least_holding_squeeze_rad"] is None
            else f"{d['least_holding_squeeze_rad']:g} rad",
            f"{d['supervisor_tighten_rad']:g} rad",
            "held" if d["oracle_paper_held"] else "dropped",
            pair(d, "pressure_counts", ".1f") + " counts", pair(d, "motor_load_n", ".2f") + " N",
        ]
        for d in diag
    ]  # fmt: skip
    return markdown_table(header, rows)


# ---------------------------------------------------------------------- the evaluation
def _table(summary: dict[str, dict[str, dict]]) -> str:
    header = ["case", "method", "held", "drops", "fault-caused drops", "exceptions",
              "fault events", "most common fault"]  # fmt: skip
    return markdown_table(
        header,
        [
            [c, m, f"{s['held']:.0%}", s["drops"], s["new_drops"], s["exceptions"],
             s["fault_events"], s["top_fault"][:70]]
            for c, per in summary.items()
            for m, s in per.items()
        ],
    )  # fmt: skip


_LEGEND = (
    "drops: every trial that lost the object; fault-caused drops: drops of trials that the "
    "fault-free run (case {none!r}, the same trials) held. Drops without a fault are listed "
    "below with what the supervisor saw."
)
_DIAGNOSIS_INTRO = (
    "### Drops without a fault\n\n"
    "Trials that drop in the fault-free run: the supervisor's events and the control "
    "periods in which the detector called slip, of those in which the object slid (faster "
    f"than {_SLIDING_MM_S:g} mm/s); the least fixed squeeze (motor travel beyond touch, open loop) "
    "that holds the same object, seed and grasp; the supervisor's tightening on a fault; the "
    "same trial with the oracle (the true slip, no delay) driving the paper's grip rule; and "
    "what the supervisor could see: the grasping fingers' summed pressure and mean motor "
    "load while the hand was still and while the object slid out."
)


def evaluate_hand_faults(
    cfg: HandFaultsConfig, out_dir, executor_cfg=None, progress=print
) -> dict[str, dict[str, dict]]:
    """Every case x trial x method, then the diagnosis of every drop of the fault-free run;
    writes ``trials.jsonl``, ``faults_summary.json`` and ``faults_table.md`` into
    ``out_dir``; returns ``{case: {method: summary}}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = _specs(cfg)
    tasks = [
        (f"{case.name}/{i}", case.name, dataclasses.replace(s, injected_faults=case.faults))
        for case in cfg.cases
        for i, s in enumerate(base)
    ]
    progress(f"[faults] hand: {len(cfg.cases)} cases x {len(base)} trials")
    none = cfg.cases[0].name
    with make_executor(executor_cfg) as ex, TrialLog(out / "trials.jsonl") as log:
        _run(ex, log, tasks, "cases", _row, progress)
        rows = [log.get(t[0]) for t in tasks]
        dropped = [i for i, r in enumerate(rows[: len(base)]) if not r["held"]]
        _run(ex, log, _diagnosis_tasks(cfg, base, dropped), "diagnosis", _diagnosis_row, progress)
        diag = _diagnoses(cfg, base, {r["key"]: r for r in log.rows()})
    methods = list(dict.fromkeys(s.method for s in base))

    def of(case: str, m: str) -> list[dict]:
        return [r for r in rows if r["case"] == case and r["method"] == m]

    summary = {
        case.name: {m: _summary(of(case.name, m), of(none, m)) for m in methods}
        for case in cfg.cases
    }
    doc = {
        "cases": {c.name: [fault_label(f) for f in c.faults] for c in cfg.cases},
        "summary": summary,
        "fault_free_drops": diag,
    }
    write_json(out / "faults_summary.json", doc)
    text = _table(summary) + "\n\n" + _LEGEND.format(none=none) + "\n"
    if diag:
        text += "\n" + _DIAGNOSIS_INTRO + "\n\n" + _diagnosis_table(diag) + "\n"
    write_text(out / "faults_table.md", text)
    return summary
