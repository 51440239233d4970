"""What the pivot evaluations produce: trial records and summary dataclasses.

:class:`TrialRecord` is one controller on one trial (spec + result); :func:`summarise`
turns records into a :class:`MethodSummary`; :class:`PivotSummary` and
:class:`TransportSummary` are what the reports (:mod:`slipkit.pivot.experiments.report`)
render and what ``pivot_summary.json`` / ``transport_summary.json`` hold.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from slipkit.core.config import to_dict
from slipkit.pivot.control.corrective import CorrectiveConfig
from slipkit.pivot.control.lookahead import LookaheadFit
from slipkit.pivot.experiments.episode import TrialResult, TrialSpec

__all__ = [
    "PaperResults",
    "PAPER",
    "TrialRecord",
    "MethodSummary",
    "MethodResults",
    "PivotSummary",
    "TransportSummary",
    "summarise",
    "object_family",
]


@dataclass(frozen=True)
class PaperResults:
    """The paper's numbers (real UR5 + Robotiq, DPM controller)."""

    within_10_deg: float = 0.80
    within_5_deg: float = 0.50
    transport_success: float = 0.70


PAPER = PaperResults()


@dataclass(frozen=True)
class TrialRecord:
    """One controller (``method``) on one trial."""

    method: str
    spec: TrialSpec
    result: TrialResult
    #: whether the fully closed gripper holds the object at the target (the validated
    #: friction law, :func:`slipkit.pivot.feasibility.holdable`); infeasible trials are
    #: reported apart, never counted as the controller's
    feasible: bool = True

    def row(self) -> dict[str, Any]:
        """The ``trials.jsonl`` row: the result, the controller and the trial's draw."""
        s = self.spec
        return {
            **self.result.record(),
            "method": self.method,
            "target_deg": s.target_deg,
            "object_set": s.object_set,
            "object": s.object.name,
            "seed": s.seed,
            "command_latency_s": s.command_latency_s,
            "sensing_delay_steps": s.sensing_delay_steps,
            "open_force_n": s.open_force_n,
            "feasible": self.feasible,
            "family": object_family(s.object),
        }


@dataclass(frozen=True)
class MethodSummary:
    """Final-angle errors of one controller over a group of trials (drops count as misses)."""

    trials: int
    mean_abs_error_deg: float
    median_abs_error_deg: float
    p90_abs_error_deg: float
    within_5_deg: float
    within_10_deg: float
    drops: int
    truncated: int
    median_time_to_rest_s: float
    median_open_to_rest_s: float
    mean_corrections: float
    corrected_share: float
    #: the same trials scored where slip control ended, before any wrist recovery (what
    #: the controller gives without the end-effector turn; drops count as misses)
    slip_within_5_deg: float = math.nan
    slip_within_10_deg: float = math.nan
    #: share of trials the wrist recovery turned, and their median |turn| (deg)
    wrist_share: float = 0.0
    median_wrist_turn_deg: float = math.nan


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if len(x) else math.nan


def _share(mask: np.ndarray) -> float:
    """The share of true values (NaN for none: a method that did not run on a set)."""
    return float(np.mean(mask)) if len(mask) else math.nan


def _slip_error(r: TrialResult) -> float:
    """|error| where slip control ended (the final one when that was not recorded)."""
    end = r.slip_final_deg if math.isfinite(r.slip_final_deg) else r.final_deg
    return abs(r.error_deg + end - r.final_deg)


def summarise(results: list[TrialResult]) -> MethodSummary:
    err = np.array([abs(r.error_deg) if not r.dropped else 1e9 for r in results])
    finite = err[err < 1e9]
    kept = [r for r in results if not r.dropped]
    rest = np.array([r.time_to_rest_s for r in kept])
    open_rest = np.array([r.closed_at_s + r.time_to_rest_s for r in kept])
    corr = np.array([r.corrections for r in results])
    slip = np.array([_slip_error(r) if not r.dropped else 1e9 for r in results])
    turns = np.array([abs(r.wrist_turn_deg) for r in results if r.wrist_turns > 0])
    return MethodSummary(
        trials=len(results),
        mean_abs_error_deg=float(finite.mean()) if len(finite) else math.nan,
        median_abs_error_deg=_median(err),
        p90_abs_error_deg=float(np.percentile(err, 90)) if len(err) else math.nan,
        within_5_deg=_share(err <= 5.0),
        within_10_deg=_share(err <= 10.0),
        drops=int(sum(r.dropped for r in results)),
        truncated=int(sum(r.truncated for r in results)),
        median_time_to_rest_s=_median(rest),
        median_open_to_rest_s=_median(open_rest),
        mean_corrections=float(np.mean(corr)) if len(corr) else 0.0,
        corrected_share=float(np.mean(corr > 0)) if len(corr) else 0.0,
        slip_within_5_deg=_share(slip <= 5.0),
        slip_within_10_deg=_share(slip <= 10.0),
        wrist_share=float(np.mean([r.wrist_turns > 0 for r in results])) if results else 0.0,
        median_wrist_turn_deg=_median(turns),
    )


def object_family(obj) -> str:
    """The object's family in the reports: its shape and its mass class."""
    mass = "light" if obj.mass_kg < 0.15 else "heavy" if obj.mass_kg >= 0.3 else "medium"
    return f"{obj.shape} {mass}"


@dataclass(frozen=True)
class MethodResults:
    """One controller on one object set: overall, per target (keyed by ``str(target)``, or
    a target range ``"lo-hi"`` for random targets) and per object family."""

    overall: MethodSummary
    per_target: dict[str, MethodSummary]
    per_family: dict[str, MethodSummary] = dataclasses.field(default_factory=dict)


@dataclass(frozen=True)
class PivotSummary:
    """The pivot evaluation: the calibrated look-ahead and every controller per object set."""

    paper: PaperResults
    lookahead_fit: LookaheadFit
    corrective: CorrectiveConfig
    sets: dict[str, dict[str, MethodResults]]
    #: per object set: trials left out because the fully closed gripper cannot hold the
    #: object at the target (by the validated friction law)
    infeasible: dict[str, int] = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "paper": dataclasses.asdict(self.paper),
            "lookahead_fit": dataclasses.asdict(self.lookahead_fit),
            "corrective": to_dict(self.corrective),
            "sets": {
                name: {m: dataclasses.asdict(r) for m, r in per.items()}
                for name, per in self.sets.items()
            },
            "infeasible": dict(self.infeasible),
        }


@dataclass(frozen=True)
class TransportSummary:
    """The dynamic transport task: share of trials that ended near horizontal, not dropped."""

    config: Any  # the TransportConfig
    trials: int
    success_rate: float
    paper_success_rate: float
    median_abs_error_deg: float
    drops: int
    #: success scored where slip control ended, before any wrist recovery
    slip_success_rate: float = math.nan
    #: share of trials the wrist recovery turned
    wrist_share: float = 0.0
    #: trials left out: the fully closed gripper cannot hold their object at 90 deg
    infeasible: int = 0

    def to_json(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "config": to_dict(self.config)}
