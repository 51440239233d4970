"""``slipkit evaluate --task physics``: the worlds measured against the friction laws.

One task over both robots: the pivot world's suite
(:func:`slipkit.pivot.experiments.physics.run_pivot_physics`) and the hand world's, each
returning :class:`~slipkit.core.validation.LawCheck` results, rendered into one
``report.md`` (a pass/fail per law with its tolerance, predicted-vs-measured plots) and
``summary.json``. The command exits with status 1 when a law fails.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.executor import ExecutorConfig
from slipkit.core.registry import task
from slipkit.core.validation import write_physics_report
from slipkit.hand.experiments.physics import HandPhysicsConfig, run_hand_physics
from slipkit.pivot.experiments.physics import PivotPhysicsConfig, run_pivot_physics

__all__ = ["PhysicsSuiteConfig", "run_physics"]

ROBOTS = ("pivot", "hand")


@dataclass(frozen=True)
class PhysicsSuiteConfig:
    """Which worlds to validate and each one's sweep."""

    robots: tuple[str, ...] = param(ROBOTS, doc=f"Worlds to validate: {', '.join(ROBOTS)}.")
    pivot: PivotPhysicsConfig = param(PivotPhysicsConfig(), doc="The pivot world's sweep.")
    hand: HandPhysicsConfig = param(HandPhysicsConfig(), doc="The hand world's sweep.")

    def __post_init__(self) -> None:
        validate(self)
        unknown = sorted(set(self.robots) - set(ROBOTS))
        if not self.robots or unknown:
            raise ConfigError(
                f"robots = {list(self.robots)} is out of range: allowed a non-empty subset "
                f"of {', '.join(ROBOTS)}"
            )

    def quick(self) -> PhysicsSuiteConfig:
        return dataclasses.replace(self, pivot=self.pivot.quick(), hand=self.hand.quick())


@task(
    "physics",
    config=PhysicsSuiteConfig,
    help="measure the worlds against the friction laws (pass/fail per law, plots)",
)
def run_physics(cfg: PhysicsSuiteConfig, run_dir: Path, executor: ExecutorConfig) -> None:
    t0 = time.perf_counter()
    checks = []
    if "pivot" in cfg.robots:
        checks += run_pivot_physics(cfg.pivot, run_dir)
    if "hand" in cfg.robots:
        checks += run_hand_physics(cfg.hand, run_dir)
    failed = [f"{c.robot}/{c.law}" for c in checks if not c.passed]
    preamble = (
        f"{len(checks) - len(failed)} of {len(checks)} laws pass "
        f"({time.perf_counter() - t0:.0f} s). Each section: the conditions swept, the "
        "prediction, the measurement and the deviation in the law's unit."
    )
    report = write_physics_report(checks, run_dir, preamble=preamble)
    print(f"physics: {len(checks) - len(failed)}/{len(checks)} laws pass; report: {report}")
    if failed:
        print(f"physics: FAILED: {', '.join(failed)}")
        raise SystemExit(1)  # the report is written; a failed law fails the command
