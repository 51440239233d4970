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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.executor import make_executor
from slipkit.core.faults import FaultCase, FaultSpec, fault_label
from slipkit.core.progress import progress as progress_bar
from slipkit.core.report import markdown_table
from slipkit.core.runs import TrialLog, write_json, write_text
from slipkit.hand.control.grip import GRIP_NAMES
from slipkit.hand.control.slip_detection import DETECTOR_NAMES, LEARNED_DETECTORS
from slipkit.hand.control.supervisor import HandGuardConfig
from slipkit.hand.experiments.hold_trial import ClosedLoopSpec, run_trial
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS, HandObjectSpec

__all__ = ["HandFaultsConfig", "default_hand_cases", "evaluate_hand_faults"]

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


def _specs(cfg: HandFaultsConfig) -> list[ClosedLoopSpec]:
    """The closed-loop trials of one case (the same for every case)."""
    out = []
    for obj in cfg.objects:
        for roll in cfg.rolls_deg:
            for dist in cfg.disturbances:
                for k in range(cfg.trials):
                    for det, grip in zip(cfg.detectors, cfg.grips, strict=True):
                        out.append(
                            ClosedLoopSpec(
                                obj, obj.name, roll, dist, cfg.seed + 7 + 101 * k,
                                mass_spread=0.15, depth_jitter_mm=5.5,
                                supervisor=cfg.supervisor,
                                detector=det, grip=grip, method=f"{det}+{grip}",
                            )
                        )  # fmt: skip
    return out


def _row(key: str, case: str, result) -> dict[str, Any]:
    held = bool(result.metrics.held) if result.metrics is not None else False
    return {
        "key": key,
        "case": case,
        "method": result.spec.method,
        "object_name": result.spec.object_name,
        "roll": result.spec.roll,
        "seed": result.spec.seed,
        "touch_failed": result.touch_failed,
        "held": held,
        "max_slip_mm": result.metrics.max_slip_mm if result.metrics is not None else None,
        "faults": list(result.faults),
    }


def _summary(rows: list[dict], baseline: list[dict]) -> dict[str, Any]:
    """One case and method; ``new_drops``: drops of trials that the fault-free run
    (``baseline``, the same trials in the same order) held."""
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


def evaluate_hand_faults(
    cfg: HandFaultsConfig, out_dir, executor_cfg=None, progress=print
) -> dict[str, dict[str, dict]]:
    """Every case x trial x method; writes ``trials.jsonl``, ``faults_summary.json`` and
    ``faults_table.md`` into ``out_dir``; returns ``{case: {method: summary}}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = _specs(cfg)
    tasks = []
    for case in cfg.cases:
        for i, s in enumerate(base):
            tasks.append(
                (f"{case.name}/{i}", case.name, dataclasses.replace(s, injected_faults=case.faults))
            )
    progress(f"[faults] hand: {len(cfg.cases)} cases x {len(base)} trials")
    with make_executor(executor_cfg) as ex, TrialLog(out / "trials.jsonl") as log:
        todo = [t for t in tasks if t[0] not in log]
        if len(todo) < len(tasks):
            progress(f"[faults] hand: resuming, {len(tasks) - len(todo)} trials already done")
        with progress_bar(len(tasks), "[faults] hand", len(tasks) - len(todo), "trials") as bar:
            for j, result in ex.imap_unordered(run_trial, [t[2] for t in todo]):
                log.append(_row(todo[j][0], todo[j][1], result))
                bar.update()
        rows = [log.get(t[0]) for t in tasks]
    methods = list(dict.fromkeys(s.method for s in base))

    def of(case: str, m: str) -> list[dict]:
        return [r for r in rows if r["case"] == case and r["method"] == m]

    none = cfg.cases[0].name
    summary = {
        case.name: {m: _summary(of(case.name, m), of(none, m)) for m in methods}
        for case in cfg.cases
    }
    header = ["case", "method", "held", "drops", "new drops", "exceptions", "fault events",
              "most common fault"]  # fmt: skip
    table = markdown_table(
        header,
        [
            [
                c,
                m,
                f"{s['held']:.0%}",
                s["drops"],
                s["new_drops"],
                s["exceptions"],
                s["fault_events"],
                s["top_fault"][:70],
            ]
            for c, per in summary.items()
            for m, s in per.items()
        ],
    )
    doc = {
        "cases": {c.name: [fault_label(f) for f in c.faults] for c in cfg.cases},
        "summary": summary,
    }
    write_json(out / "faults_summary.json", doc)
    write_text(out / "faults_table.md", table + "\n")
    return summary
