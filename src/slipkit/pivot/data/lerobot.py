"""The pivot demonstrations as a LeRobot v3.0 dataset (the format: :mod:`slipkit.core.lerobot`).

Features: the named channels (``observation.tactile.static`` 56 taxels in kPa,
``observation.tactile.dynamic``, ``observation.ee_angle``, ``observation.gripper_closing``,
``observation.accelerometer``), ``observation.state`` (the paper's 60 model inputs in the
order of :data:`STATE_NAMES`, what LeRobot policies read), ``action`` (the gripper closing
value in force) and the labels ``label.accel_angle`` / ``label.true_angle``. Features of
one value are scalar columns, as LeRobot keeps them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core import lerobot as fmt
from slipkit.core.lerobot import STAT_NAMES, DatasetEpisode, DatasetError, Feature, Schema

__all__ = [
    "FEATURES",
    "SCHEMA",
    "STATE_NAMES",
    "Stager",
    "finalize",
    "read_dataset",
    "STAT_NAMES",
    "DatasetEpisode",
    "DatasetError",
]

_TAXEL_NAMES = [f"{pad}_r{r}c{c}" for pad in ("left", "right") for r in range(7) for c in range(4)]
#: ``observation.state``: the paper's 60 inputs (static taxels, dynamic, a, g)
STATE_NAMES = [*_TAXEL_NAMES, "dynamic_left", "dynamic_right", "ee_angle_deg", "closing_0_255"]

FEATURES: tuple[Feature, ...] = (
    Feature("observation.state", "state", "float32", (60,), STATE_NAMES, "kPa|a.u.|deg|counts"),
    Feature("observation.tactile.static", "static", "float32", (56,), _TAXEL_NAMES, "kPa"),
    Feature("observation.tactile.dynamic", "dynamic", "float32", (2,), ["left", "right"], "a.u."),
    Feature("observation.ee_angle", "ee_angle", "float32", (1,), ["ee_angle_deg"], "deg"),
    Feature(
        "observation.gripper_closing", "grip_closing", "float32", (1,), ["closing_0_255"], "counts"
    ),
    Feature(
        "observation.accelerometer", "accelerometer", "float32", (3,), ["x", "y", "z"], "m/s^2"
    ),
    Feature("action", "command", "float32", (1,), ["grip_position_0_255"], "counts"),
    Feature("label.accel_angle", "accel_angle", "float32", (1,), ["angle_deg"], "deg"),
    Feature("label.true_angle", "true_angle", "float32", (1,), ["angle_deg"], "deg"),
)
SCHEMA = Schema("robotiq_2f85_tactile_pivot_sim", 100, FEATURES)


def _with_state(episode: dict[str, Any]) -> dict[str, Any]:
    n = len(episode["timestamp"])
    parts = [episode[k] for k in ("static", "dynamic", "ee_angle", "grip_closing")]
    state = np.concatenate([np.asarray(p, np.float32).reshape(n, -1) for p in parts], axis=1)
    return {**episode, "state": state}


class Stager(fmt.Stager):
    """Staging of pivot demonstrations (``observation.state`` built from the channels)."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(root, SCHEMA)

    def write(self, episode: dict[str, Any]) -> None:
        super().write(_with_state(episode))


def finalize(root: str | Path, task: str, extra_info: dict, expected_episodes: int) -> dict:
    """Commit the staged demonstrations as the v3 dataset (:func:`slipkit.core.lerobot.finalize`)."""
    return fmt.finalize(root, SCHEMA, task, extra_info, expected_episodes)


def read_dataset(
    root: str | Path, *, require_complete: bool = True, world: dict | None = None
) -> tuple[dict, list[DatasetEpisode]]:
    """Validated demonstrations; ``world``: the world config (``to_dict``) they must have been
    recorded with."""
    configs = {"world": world} if world is not None else None
    return fmt.read_dataset(root, SCHEMA, require_complete=require_complete, configs=configs)
