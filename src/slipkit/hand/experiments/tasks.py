"""The hand's runnable tasks (paper 001), registered with :func:`slipkit.core.registry.task`.

* ``slipkit evaluate --task hold`` (:class:`~.hold.HoldConfig`): touch, slip detection and
  grip stabilisation;
* ``slipkit evaluate --task rigidity`` (:class:`~.rigidity.RigidityConfig`): rigid or
  deformable, the stiffness estimate and the class-aware grip;
* ``slipkit calibrate-rigidity`` (task ``rigidity``, the same config): the classifiers'
  thresholds and the grip loads from labelled grasps.

The CLI makes the run folder, writes ``config.json`` and calls the runner with it.
"""

from __future__ import annotations

from pathlib import Path

from slipkit.core.executor import ExecutorConfig
from slipkit.core.registry import task
from slipkit.hand.experiments.hold import HoldConfig, run_hold

__all__ = ["hold"]


@task(
    "hold",
    config=HoldConfig,
    help="touch, slip detection and grip stabilisation of the barometric hand (paper 001)",
    flags={"seed": "seed", "trials": "trials", "objects": "objects"},
)
def hold(cfg: HoldConfig, run_dir: Path, executor: ExecutorConfig) -> None:
    run_hold(cfg, run_dir, executor)
