"""Real sessions into the pivot's LeRobot dataset: hardware runs and ROS bags.

Both write the demonstrations' dataset (:mod:`slipkit.pivot.data.lerobot`: the same
features, so ``slipkit train`` reads them). On hardware there is no simulator truth:
``label.accel_angle`` is the object IMU's angle (the paper's labels) and
``label.true_angle`` repeats it (``info.json`` says so under ``slipkit.labels``).

**Bag import** (:func:`import_bags`): one bag, one episode. The mapping file
(:mod:`slipkit.core.bags`) must map the channels :data:`BAG_CHANNELS` (``static`` 56
taxels in kPa, left pad then right, row-major; ``dynamic`` 2; ``ee_angle`` deg;
``grip_closing`` counts; ``command`` the closing value sent, counts; ``accelerometer`` 3,
m/s^2 in the object frame). ``examples/pivot_bag_mapping.yaml`` in this package is the
documented example for a gripper + tactile topic set (``std_msgs/Float32MultiArray`` for
the arrays, ``sensor_msgs/JointState`` for the gripper and the arm, ``sensor_msgs/Imu`` for
the object's accelerometer).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.bags import BagMapping, load_bag_mapping, read_bag
from slipkit.core.config import ConfigError
from slipkit.pivot.data.lerobot import Stager, finalize
from slipkit.pivot.experiments.demonstrations import TASK
from slipkit.pivot.sensors.accelerometer import accel_angle_deg, unwrap_deg

__all__ = [
    "BAG_CHANNELS",
    "EXAMPLE_BAG_MAPPING",
    "LABELS_NOTE",
    "labels_from_accelerometer",
    "episode_from_bag",
    "import_bags",
]

#: The channels a pivot bag mapping must give, with their widths.
BAG_CHANNELS: dict[str, int] = {
    "static": 56,
    "dynamic": 2,
    "ee_angle": 1,
    "grip_closing": 1,
    "command": 1,
    "accelerometer": 3,
}
#: The documented example mapping (a gripper + tactile topic set).
EXAMPLE_BAG_MAPPING = Path(__file__).parent / "examples" / "pivot_bag_mapping.yaml"
#: What ``info.json`` says about the labels of a real session.
LABELS_NOTE = (
    "real session: label.accel_angle is the object IMU's angle; label.true_angle repeats it "
    "(no simulator truth)"
)


def labels_from_accelerometer(accel: np.ndarray) -> np.ndarray:
    """The accelerometer angle per frame (unwrapped), deg: the paper's labels."""
    out = np.empty(len(accel))
    prev = math.nan
    for i, a in enumerate(np.asarray(accel, float)):
        angle = accel_angle_deg(a)
        prev = angle if math.isnan(prev) else unwrap_deg(angle, prev)
        out[i] = prev
    return out


def episode_from_bag(channels: Mapping[str, np.ndarray], timestamps_s, meta: dict) -> dict:
    """One episode's arrays (the demonstrations' keys) from a bag's channels."""
    for name, width in BAG_CHANNELS.items():
        if name not in channels:
            raise ConfigError(f"channels.{name}: the pivot import needs it (see BAG_CHANNELS)")
        got = channels[name].shape[1]
        if got != width:
            raise ConfigError(f"channels.{name}: {got} values per frame, the pivot needs {width}")
    labels = labels_from_accelerometer(channels["accelerometer"]).astype(np.float32)
    f32 = {k: np.asarray(channels[k], np.float32) for k in BAG_CHANNELS}
    return {
        "static": f32["static"],
        "dynamic": f32["dynamic"],
        "ee_angle": f32["ee_angle"][:, 0],
        "grip_closing": f32["grip_closing"][:, 0],
        "accelerometer": f32["accelerometer"],
        "command": f32["command"][:, 0],
        "accel_angle": labels,
        "true_angle": labels.copy(),
        "timestamp": np.asarray(timestamps_s, np.float32),
        "meta": meta,
    }


def import_bags(
    bags: Sequence[str | Path],
    mapping: BagMapping | str | Path,
    out: str | Path,
    types: Mapping[str, str] | None = None,
) -> dict:
    """Import ``bags`` (one episode each) into a pivot dataset at ``out``; its info."""
    if not isinstance(mapping, BagMapping):
        mapping = load_bag_mapping(mapping)
    if int(round(mapping.rate_hz)) != 100:
        raise ConfigError(f"rate_hz = {mapping.rate_hz:g}: the pivot dataset is 100 Hz")
    if not bags:
        raise ConfigError("no bags to import")
    stager = Stager(out)
    stager.clear()
    starts = []
    for k, bag in enumerate(bags):
        data = read_bag(bag, mapping, types)
        meta: dict[str, Any] = {"episode_index": k, "bag": Path(bag).name, "messages": data.topics}
        episode = episode_from_bag(data.channels, data.timestamps_s, meta)
        starts.append(float(episode["accel_angle"][0]))
        stager.write(episode)
    mapping_doc = json.loads(
        json.dumps(
            {
                "rate_hz": mapping.rate_hz,
                "channels": {
                    c.name: {"topic": c.topic, "fields": list(c.fields), "scale": c.scale,
                             "offset": c.offset}
                    for c in mapping.channels
                },
            }
        )
    )  # fmt: skip
    extra = {
        "configs": {
            "world": {},
            # the start angle the model's evaluation reads: the sessions' median first label
            "demonstrations": {"initial_rotation_deg": float(np.median(starts))},
            "bag_import": mapping_doc,
        },
        "task_description": TASK,
        "labels": LABELS_NOTE,
    }
    return finalize(out, TASK, extra_info=extra, expected_episodes=len(bags))
