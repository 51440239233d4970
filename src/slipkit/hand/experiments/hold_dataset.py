"""The hold evaluation's recordings as a LeRobot v3.0 dataset (format: :mod:`slipkit.core.lerobot`).

One episode per fixed-grip recording (the detectors' training and test data), 250 Hz, from
the start of the movement to the end of the hold. Features: ``observation.pressure`` (the 27
barometer values, fingers 0..2 x sensors 0..8, counts), ``observation.motor_load`` (N),
``observation.motor_position`` (rad), ``observation.state`` (the three concatenated, what
LeRobot policies read), ``observation.arm_moving``, ``action`` (the three motor targets
commanded, rad), and the labels ``label.slipping`` (the true slip label), ``label.slip_mm``
and ``label.grip_force`` (the grasp fingers' mean normal force, N). The episode's task names
the disturbance; its metadata the object, the orientation, the squeeze level, the seed and
the split.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slipkit.core.lerobot import DatasetEpisode, Feature, Schema, Stager, finalize, read_dataset
from slipkit.hand.interface import CONTROL_DT_S, N_FINGERS, N_SENSORS
from slipkit.hand.world import PULL_PROFILES

__all__ = ["SCHEMA", "TASKS", "write_recordings", "read_recordings"]

_PRESSURE = [f"f{f}_s{i}" for f in range(N_FINGERS) for i in range(N_SENSORS)]
_FINGERS = [f"finger{f}" for f in range(N_FINGERS)]
SCHEMA = Schema(
    "reflex_takktile_hand_sim",
    int(round(1 / CONTROL_DT_S)),
    (
        Feature("observation.state", "state", "float32", (33,),
                [*_PRESSURE, *(f"load_{n}" for n in _FINGERS), *(f"pos_{n}" for n in _FINGERS)],
                "counts|N|rad"),
        Feature("observation.pressure", "pressure", "float32", (27,), _PRESSURE, "counts"),
        Feature("observation.motor_load", "motor_load", "float32", (3,), _FINGERS, "N"),
        Feature("observation.motor_position", "motor_position", "float32", (3,), _FINGERS, "rad"),
        Feature("observation.arm_moving", "moving", "float32", (1,), ["moving"], "0|1"),
        Feature("action", "command", "float32", (3,), _FINGERS, "rad"),
        Feature("label.slipping", "label", "float32", (1,), ["slipping"], "0|1"),
        Feature("label.slip_mm", "slip_mm", "float32", (1,), ["slip_mm"], "mm"),
        Feature("label.grip_force", "grip", "float32", (1,), ["grip_n"], "N"),
    ),
)  # fmt: skip
TASKS = {
    "gravity": "hold the grasped object while the arm lifts and carries it",
    "pull": "hold the grasped object while the arm lifts and carries it and a pull tugs at it",
    **{
        profile: f"hold the grasped object while the arm moves and a {profile} pull tugs at it"
        for profile in PULL_PROFILES
    },
}
_META = ("object_name", "roll", "disturbance", "seed", "level", "ramp", "split", "mass_kg")


def _episode(k: int, row: dict) -> dict:
    tr = row["trace"]
    n = len(tr["label"])
    pressure = np.asarray(tr["pressure"], np.float32).reshape(n, -1)
    state = np.concatenate([pressure, tr["motor_load"], tr["motor_position"]], axis=1)
    meta = {key: row.get(key) for key in _META}
    meta.update(episode_index=k, task=TASKS[row["disturbance"]])
    return {
        **{key: np.asarray(tr[key], np.float32) for key in ("moving", "label", "slip_mm", "grip")},
        "state": state,
        "pressure": pressure,
        "motor_load": tr["motor_load"],
        "motor_position": tr["motor_position"],
        "command": tr["command"],
        "timestamp": np.arange(n) * CONTROL_DT_S,
        "meta": meta,
    }


def write_recordings(root: str | Path, recordings: list[dict], configs: dict) -> dict:
    """Stage and commit every recording that has a trace (``run_trial`` records with
    ``record=True``); ``configs``: what they were recorded with (kept in ``info.json``)."""
    rows = [r for r in recordings if r.get("trace") is not None]
    stager = Stager(root, SCHEMA)
    stager.clear()  # a re-run writes the recordings anew
    for k, row in enumerate(rows):
        stager.write(_episode(k, row))
    extra = {"configs": configs, "task_description": TASKS["gravity"]}
    return finalize(root, SCHEMA, TASKS["gravity"], extra, expected_episodes=len(rows))


def read_recordings(root: str | Path) -> tuple[dict, list[DatasetEpisode]]:
    """The validated recordings dataset."""
    return read_dataset(root, SCHEMA)
