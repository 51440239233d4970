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
from slipkit.core.registry import declare_robot, task
from slipkit.hand.distribution import sample
from slipkit.hand.experiments.hold import HoldConfig, run_hold
from slipkit.hand.experiments.rigidity import RigidityConfig, calibrate_rigidity, run_rigidity
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorldConfig

__all__ = ["hold", "rigidity", "calibrate"]

declare_robot(
    "hand",
    object_spec=HandObjectSpec,
    world_config=HandWorldConfig,
    sample_objects=lambda n, seed: sample(n, seed),
)


@task(
    "hold",
    config=HoldConfig,
    help="touch, slip detection and grip stabilisation of the barometric hand (paper 001)",
    flags={
        "seed": "seed",
        "trials": "trials",
        "objects": "objects",
        "rolls": "rolls_deg",
        "disturbances": "disturbances",
        "pull_profile": "pull.pull_profile",
        "pull_max_n": "pull.pull_max_n",
        "pull_rate": "pull.pull_rate_n_s",
        "pull_start": "pull.pull_start_s",
        "pull_duration": "pull.pull_duration_s",
        "pull_frequency": "pull.pull_frequency_hz",
        "pull_direction": "pull.pull_direction",
        "motion": "motion",
        "protocol": "protocol",
        "train_scenarios": "train_scenarios",
        "eval_scenarios": "eval_scenarios",
        "train_seed": "train_seed",
        "eval_seed": "eval_seed",
        "videos": "videos",
        "rerun": "rerun",
    },
    resumable=True,
)
def hold(cfg: HoldConfig, run_dir: Path, executor: ExecutorConfig) -> None:
    run_hold(cfg, run_dir, executor)


@task(
    "rigidity",
    config=RigidityConfig,
    help="rigid or deformable: the paper's classifier, the stiffness estimate, the grip study",
    flags={
        "seed": "seed",
        "trials": "grasps",
        "objects": "test_objects",
        "calibration": "calibration",
        "calibration_objects": "calibration_objects",
        "protocol": "protocol",
        "train_seed": "train_seed",
        "eval_seed": "eval_seed",
        "calibration_draws": "calibration_draws",
        "test_draws": "test_draws",
    },
    resumable=True,
)
def rigidity(cfg: RigidityConfig, run_dir: Path, executor: ExecutorConfig) -> None:
    run_rigidity(cfg, run_dir, executor)


@task(
    "rigidity",
    config=RigidityConfig,
    command="calibrate-rigidity",
    help="choose the rigidity classifiers' thresholds and grip loads from labelled grasps",
    flags={
        "seed": "seed",
        "trials": "grasps",
        "objects": "calibration_objects",
        "protocol": "protocol",
        "train_seed": "train_seed",
        "calibration_draws": "calibration_draws",
    },
)
def calibrate(cfg: RigidityConfig, run_dir: Path, executor: ExecutorConfig) -> None:
    calibrate_rigidity(cfg, run_dir, executor)
