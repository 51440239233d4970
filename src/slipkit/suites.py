"""Evaluations across robots: ``slipkit evaluate --task faults``.

The fault evaluation runs each robot's own suite (:mod:`slipkit.pivot.experiments.faults`,
:mod:`slipkit.hand.experiments.faults`) into a sub-folder of the run (``pivot/``,
``hand/``) and writes one ``faults_report.md`` with both tables. It sits above the robot
packages (they stay independent of each other) and below the registry, which imports it
with the robots' task modules.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.executor import ExecutorConfig
from slipkit.core.registry import task
from slipkit.core.runs import write_text
from slipkit.hand.experiments.faults import HandFaultsConfig, evaluate_hand_faults
from slipkit.pivot.experiments.evaluation import CALIBRATION_OBJECTS
from slipkit.pivot.experiments.faults import PivotFaultsConfig, evaluate_faults
from slipkit.pivot.experiments.tasks import DEFAULT_DATASET, check_model_and_data
from slipkit.pivot.objects import ObjectSpec, bundled_object_set
from slipkit.pivot.world import PivotWorldConfig

__all__ = ["FaultSuiteConfig", "run_faults"]

_ROBOTS = ("pivot", "hand")
_IN_RANGE = bundled_object_set("pivot_in_range")


@dataclass(frozen=True)
class FaultSuiteConfig:
    """The fault evaluation of both robots (``robots`` chooses)."""

    robots: tuple[str, ...] = param(_ROBOTS, doc="Robots to evaluate: pivot and/or hand.")
    world: PivotWorldConfig = param(PivotWorldConfig(), doc="The pivot world (without faults).")
    pivot: PivotFaultsConfig = param(PivotFaultsConfig(), doc="The pivot fault cases and trials.")
    model: str = param("", doc="model.onnx of the pivot (slipkit train or slipkit demo).")
    data: str = param(DEFAULT_DATASET, doc="Demonstrations dataset (the open-loop baseline).")
    objects: tuple[ObjectSpec, ...] = param(_IN_RANGE, doc="Pivot objects of the trials.")
    calibration_objects: tuple[ObjectSpec, ...] = param(
        CALIBRATION_OBJECTS,
        doc="Pivot objects of the (fault-free) look-ahead calibration (default: training "
        "draws of the object distribution, never the evaluated objects).",
    )
    hand: HandFaultsConfig = param(HandFaultsConfig(), doc="The hand fault cases and trials.")

    def __post_init__(self) -> None:
        validate(self)
        if not self.robots or any(r not in _ROBOTS for r in self.robots):
            raise ConfigError(f"robots = {list(self.robots)!r}: allowed pivot, hand")
        if self.world.injected_faults:
            raise ConfigError("world.injected_faults must be empty: the cases inject the faults")

    def quick(self) -> FaultSuiteConfig:
        return dataclasses.replace(self, pivot=self.pivot.quick(), hand=self.hand.quick())

    def check(self) -> None:
        """Before the run: the pivot's model and dataset exist (if the pivot is evaluated),
        the hand's hold run of ``hand.learned_from`` holds a usable detector (if given)."""
        if "pivot" in self.robots:
            check_model_and_data(self.model, self.data)
        if "hand" in self.robots:
            self.hand.check()


def _robots(cfg: FaultSuiteConfig, value: str) -> FaultSuiteConfig:
    """pivot, hand or both (pivot,hand)."""
    names = tuple(v.strip() for v in str(value).split(",") if v.strip())
    return dataclasses.replace(cfg, robots=names)


def _trials(cfg: FaultSuiteConfig, n: int) -> FaultSuiteConfig:
    """Trials per target and case (pivot) and per condition and case (hand)."""
    r = dataclasses.replace
    ev = r(cfg.pivot.evaluation, trials_per_target=n)
    return r(cfg, pivot=r(cfg.pivot, evaluation=ev), hand=r(cfg.hand, trials=n))


@task(
    "faults",
    config=FaultSuiteConfig,
    help="every fault (dead pad or finger, NaN, stuck, saturated, stall, lost frames and "
    "commands, latency) on the same trials as the fault-free run, both robots",
    flags={
        "model": "model",
        "data": "data",
        "robots": _robots,
        "trials": _trials,
        "learned_from": "hand.learned_from",
    },
    resumable=True,
)
def run_faults(
    cfg: FaultSuiteConfig, run_dir: Path, executor: ExecutorConfig | None = None
) -> None:
    sections = ["# Fault evaluation\n"]
    if "pivot" in cfg.robots:
        evaluate_faults(
            cfg.world, cfg.pivot, cfg.model, cfg.data, cfg.objects, cfg.calibration_objects,
            run_dir / "pivot", executor,
        )  # fmt: skip
        sections.append("## Pivot\n\n" + (run_dir / "pivot" / "faults_table.md").read_text())
    if "hand" in cfg.robots:
        evaluate_hand_faults(cfg.hand, run_dir / "hand", executor)
        sections.append("## Hand\n\n" + (run_dir / "hand" / "faults_table.md").read_text())
    text = "\n".join(sections)
    write_text(run_dir / "faults_report.md", text)
    print(text)
