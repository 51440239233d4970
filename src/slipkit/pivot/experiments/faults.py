"""The pivot fault evaluation: every controller under every injected fault, on the same trials.

Each :class:`~slipkit.core.faults.FaultCase` is a set of injected faults (:mod:`slipkit.core.faults`) put into
the world config; the first case has none (the fault-free run). Every case runs every
controller on the same trial draws (seeds, objects, openings, latencies), behind the
safety supervisor, after one fault-free calibration of the look-ahead. Per case and
controller: success (within +-5 and +-10 deg), drops, fault-caused drops (``new_drops``: of
trials the fault-free run did not drop), controller exceptions (caught by the supervisor), and the trials that
ended on a fault, with their most common reason.
Resumable like the pivot evaluation (``trials.jsonl``, ``calibration.json``).
"""

from __future__ import annotations

import collections
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.executor import make_executor
from slipkit.core.faults import FaultCase, FaultSpec, fault_label
from slipkit.core.report import markdown_table
from slipkit.core.runs import write_json, write_text
from slipkit.pivot.control.catalog import CONTROLLER_NAMES
from slipkit.pivot.experiments.episode import EndRules
from slipkit.pivot.experiments.evaluation import (
    PivotEvalConfig,
    calibrate,
    controller_specs,
    draw_specs,
    run_pivot_trials,
)

__all__ = ["PivotFaultsConfig", "default_cases", "evaluate_faults", "case_summary"]

#: the protocol opens at 0.2 s; the slip runs from about 0.3 s for 0.3-1.5 s
_MID_SLIP_S = 0.5


def default_cases() -> tuple[FaultCase, ...]:
    """The fault-free run, then one case per kind of fault (issue 14's list)."""
    t = _MID_SLIP_S
    f = FaultSpec
    return (
        FaultCase("none"),
        FaultCase("dead pad (left)", (f("dead", group=0),)),
        FaultCase("dead pad (right) mid-slip", (f("dead", group=1, start_s=t),)),
        FaultCase("10% dead taxels", (f("dead", fraction=0.1),)),
        FaultCase(
            "NaN taxel burst 50 ms",
            (f("nan", group=0, fraction=1 / 28, start_s=t, duration_s=0.05),),
        ),
        FaultCase("NaN frame burst 50 ms", (f("nan", start_s=t, duration_s=0.05),)),
        FaultCase("20% stuck taxels", (f("stuck", fraction=0.2, start_s=0.1),)),
        FaultCase("5% saturated taxels", (f("saturated", fraction=0.05),)),
        FaultCase("sensing stall 100 ms", (f("stall", start_s=t, duration_s=0.1),)),
        FaultCase("20% dropped frames", (f("drop_frames", probability=0.2),)),
        FaultCase(
            "latency spike +50 ms", (f("latency", start_s=0.2, duration_s=1.0, latency_s=0.05),)
        ),
        FaultCase("30% command loss", (f("command_loss", probability=0.3),)),
    )


@dataclass(frozen=True)
class PivotFaultsConfig:
    """The pivot fault evaluation."""

    evaluation: PivotEvalConfig = param(
        PivotEvalConfig(trials_per_target=4),
        doc="Trial draws (targets x trials_per_target per case), calibration, supervisor.",
    )
    cases: tuple[FaultCase, ...] = param(default_cases(), doc="The fault cases; first: none.")
    controllers: tuple[str, ...] = param(CONTROLLER_NAMES, doc="The controllers evaluated.")

    def __post_init__(self) -> None:
        validate(self)
        bad = [c for c in self.controllers if c not in CONTROLLER_NAMES]
        if bad or not self.controllers:
            raise ConfigError(
                f"controllers = {list(self.controllers)!r}: allowed {', '.join(CONTROLLER_NAMES)}"
            )
        names = [c.name for c in self.cases]
        if not self.cases or len(set(names)) != len(names):
            raise ConfigError("cases must be a non-empty list with distinct names")

    def quick(self) -> PivotFaultsConfig:
        ev = dataclasses.replace(self.evaluation, trials_per_target=1, calibration_trials=16)
        return dataclasses.replace(self, evaluation=ev)


def _is_exception(reason: str) -> bool:
    return " raised " in reason


def case_summary(rows: list[dict], baseline: list[dict] | None = None) -> dict[str, Any]:
    """Success, drops, exceptions and fault events of one case and controller;
    ``new_drops``: drops of trials that the fault-free run (``baseline``, the same trials in
    the same order) did not drop."""
    err = np.array([abs(r["error_deg"]) if not r["dropped"] else np.inf for r in rows])
    reasons = collections.Counter(r["fault"] for r in rows if r["fault"])
    base = rows if baseline is None else baseline
    return {
        "new_drops": int(
            sum(
                bool(r["dropped"]) and not bool(b["dropped"])
                for r, b in zip(rows, base, strict=True)
            )
        ),
        "trials": len(rows),
        "within_5_deg": float(np.mean(err <= 5.0)) if len(rows) else float("nan"),
        "within_10_deg": float(np.mean(err <= 10.0)) if len(rows) else float("nan"),
        "drops": int(sum(bool(r["dropped"]) for r in rows)),
        "exceptions": int(sum(_is_exception(r["fault"]) for r in rows)),
        "fault_trials": int(sum(reasons.values())),
        "top_fault": reasons.most_common(1)[0][0] if reasons else "",
    }


def _table(summary: dict[str, dict[str, dict]]) -> str:
    header = [
        "case",
        "controller",
        "within 5",
        "within 10",
        "drops",
        "fault-caused drops",
        "exceptions",
        "faults",
        "most common fault",
    ]
    rows = []
    for case, per in summary.items():
        for method, s in per.items():
            rows.append(
                [
                    case, method, f"{s['within_5_deg']:.0%}", f"{s['within_10_deg']:.0%}",
                    str(s["drops"]), str(s["new_drops"]), str(s["exceptions"]),
                    f"{s['fault_trials']}/{s['trials']}",
                    s["top_fault"][:70],
                ]
            )  # fmt: skip
    return markdown_table(header, rows)


def evaluate_faults(
    world_cfg,
    cfg: PivotFaultsConfig,
    model_path,
    dataset_dir,
    objects,
    calibration_objects,
    out_dir,
    executor_cfg=None,
    progress=print,
) -> dict[str, dict[str, dict]]:
    """Calibrate (fault-free), then every case x trial x controller; writes
    ``faults_summary.json`` and ``faults_table.md`` into ``out_dir`` and returns the summary
    ``{case: {controller: case_summary}}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ev = cfg.evaluation
    rules = EndRules(rest_s=ev.rest_s, supervisor=ev.supervisor)
    with make_executor(executor_cfg) as ex:
        fit = calibrate(world_cfg, ev, calibration_objects, str(model_path), ex, progress, out)
        methods = tuple(
            m for m in controller_specs(dataset_dir, fit, ev) if m.kind in cfg.controllers
        )
        specs = draw_specs(ev, objects, "faults", ev.trials_per_target, ev.targets_deg, salt=20)
        tasks = []
        for case in cfg.cases:
            world = dataclasses.replace(world_cfg, injected_faults=case.faults)
            tasks += [(world, s, methods, str(model_path), rules, False) for s in specs]
        progress(
            f"[faults] pivot: {len(cfg.cases)} cases x {len(specs)} trials x {len(methods)} controllers"
        )
        records = run_pivot_trials(ex, tasks, out, progress, label="faults")
    n = len(specs)
    per_case = [
        {
            m.kind: [
                r.result.record()
                for r in records[i * n * len(methods) : (i + 1) * n * len(methods)]
                if r.method == m.kind
            ]
            for m in methods
        }
        for i in range(len(cfg.cases))
    ]
    summary: dict[str, dict[str, dict]] = {
        case.name: {m.kind: case_summary(per_case[i][m.kind], per_case[0][m.kind]) for m in methods}
        for i, case in enumerate(cfg.cases)
    }
    doc = {
        "cases": {c.name: [fault_label(f) for f in c.faults] for c in cfg.cases},
        "summary": summary,
    }
    write_json(out / "faults_summary.json", doc)
    legend = (
        "drops: every trial that dropped the bar; fault-caused drops: drops of trials that "
        f"the fault-free run (case {cfg.cases[0].name!r}, the same trials) did not drop."
    )
    write_text(out / "faults_table.md", _table(summary) + "\n\n" + legend + "\n")
    return summary
