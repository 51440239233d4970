"""Reflex TakkTile sessions from ROS bags into a LeRobot dataset of the hand's channels.

The Reflex TakkTile driver publishes ``reflex_msgs/Hand`` (``msg/`` beside this module:
``Finger[3]`` with 9 barometer pressures and contact flags, the proximal joint and the
distal estimate; ``Motor[4]`` with joint angle, load, voltage and temperature). ROS 1
bags and ROS 2 MCAP bags carry their message definitions; for a bag without them (ROS 2
SQLite3) :data:`REFLEX_TYPES` registers these texts with rosbags' typestore (a lab with
another reflex_msgs version passes its own ``types``). ``examples/reflex_bag_mapping.yaml``
is the documented mapping of the state topic onto the channels :data:`REFLEX_CHANNELS`;
:func:`import_reflex_bags` writes one episode per bag with the features of
:data:`SCHEMA` (the hold dataset's ``observation.state`` layout: 27 pressures, the three
finger motor loads, the three finger positions), read back with :func:`read_reflex`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from slipkit.core.bags import BagMapping, load_bag_mapping, read_bag
from slipkit.core.config import ConfigError
from slipkit.core.lerobot import DatasetEpisode, Feature, Schema, Stager, finalize, read_dataset
from slipkit.hand.interface import N_FINGERS, N_SENSORS

__all__ = [
    "REFLEX_TYPES",
    "REFLEX_CHANNELS",
    "EXAMPLE_MAPPING",
    "SCHEMA",
    "import_reflex_bags",
    "read_reflex",
]

_MSG = Path(__file__).parent / "msg"
#: The reflex_msgs definitions by ROS 2 type name (what rosbags' typestore registers).
REFLEX_TYPES: dict[str, str] = {
    f"reflex_msgs/msg/{name}": (_MSG / f"{name}.msg").read_text(encoding="utf-8")
    for name in ("Hand", "Finger", "Motor")
}
#: The documented example mapping of the hand's state topic.
EXAMPLE_MAPPING = Path(__file__).parent / "examples" / "reflex_bag_mapping.yaml"
_N = N_FINGERS * N_SENSORS
#: The channels a Reflex mapping must give, with their widths.
REFLEX_CHANNELS: dict[str, int] = {
    "pressure": _N,
    "contact": _N,
    "motor_position": N_FINGERS,
    "distal": N_FINGERS,
    "motor_load": N_FINGERS + 1,
}
_PRESSURE = [f"f{f}_s{i}" for f in range(N_FINGERS) for i in range(N_SENSORS)]
_FINGERS = [f"finger{f}" for f in range(N_FINGERS)]
SCHEMA = Schema(
    "reflex_takktile_hand",
    250,
    (
        Feature("observation.state", "state", "float32", (_N + 2 * N_FINGERS,),
                [*_PRESSURE, *(f"load_{n}" for n in _FINGERS), *(f"pos_{n}" for n in _FINGERS)],
                "driver units|load|rad"),
        Feature("observation.pressure", "pressure", "float32", (_N,), _PRESSURE, "driver units"),
        Feature("observation.contact", "contact", "float32", (_N,), _PRESSURE, "0|1"),
        Feature("observation.motor_position", "motor_position", "float32", (N_FINGERS,),
                _FINGERS, "rad"),
        Feature("observation.distal", "distal", "float32", (N_FINGERS,), _FINGERS, "rad"),
        Feature("observation.motor_load", "motor_load", "float32", (N_FINGERS + 1,),
                [*_FINGERS, "preshape"], "servo load"),
    ),
)  # fmt: skip
TASK = "a recorded Reflex TakkTile session"


def _episode(k: int, bag: Path, channels: Mapping[str, np.ndarray], t: np.ndarray) -> dict:
    for name, width in REFLEX_CHANNELS.items():
        if name not in channels:
            raise ConfigError(f"channels.{name}: the Reflex import needs it")
        if channels[name].shape[1] != width:
            raise ConfigError(
                f"channels.{name}: {channels[name].shape[1]} values per frame, need {width}"
            )
    c = {k2: np.asarray(v, np.float32) for k2, v in channels.items()}
    state = np.concatenate(
        [c["pressure"], c["motor_load"][:, :N_FINGERS], c["motor_position"]], axis=1
    )
    return {**c, "state": state, "timestamp": t, "meta": {"episode_index": k, "bag": bag.name}}


def import_reflex_bags(
    bags: Sequence[str | Path],
    mapping: BagMapping | str | Path = EXAMPLE_MAPPING,
    out: str | Path = "data/reflex",
    types: Mapping[str, str] | None = None,
) -> dict:
    """One episode per bag into the dataset at ``out``; its ``info.json`` content."""
    if not isinstance(mapping, BagMapping):
        mapping = load_bag_mapping(mapping)
    if int(round(mapping.rate_hz)) != SCHEMA.fps:
        raise ConfigError(f"rate_hz = {mapping.rate_hz:g}: the hand dataset is {SCHEMA.fps} Hz")
    if not bags:
        raise ConfigError("no bags to import")
    stager = Stager(out, SCHEMA)
    stager.clear()
    for k, bag in enumerate(bags):
        data = read_bag(bag, mapping, REFLEX_TYPES if types is None else types)
        stager.write(_episode(k, Path(bag), data.channels, data.timestamps_s))
    extra = {"configs": {}, "task_description": TASK}
    return finalize(out, SCHEMA, TASK, extra, expected_episodes=len(bags))


def read_reflex(root: str | Path) -> tuple[dict, list[DatasetEpisode]]:
    """The validated Reflex dataset."""
    return read_dataset(root, SCHEMA)
