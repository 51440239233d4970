"""Recorded ROS sessions into slipkit channels: a mapping file and a bag reader (rosbags).

A **mapping file** (YAML or JSON) names, for each slipkit channel, the topic it comes
from and the message fields that fill it, with an optional linear conversion::

    rate_hz: 100                 # the slipkit frame rate the topics are resampled to
    channels:
      pressure:                  # a channel: one row of values per frame
        topic: /reflex_takktile/hand_state
        fields: ["finger[*].pressure"]   # [*]: every element, flattened in order
      joint_angles:
        topic: /reflex_takktile/hand_state
        fields: ["finger[*].proximal"]
      ee_angle:
        topic: /joint_states
        fields: ["position[5]"]
        scale: 57.29577951308232  # value = scale * field + offset (rad -> deg)
        offset: 0.0

A field path is dotted attribute names with ``[i]`` (one element) or ``[*]`` (all
elements); a channel with several fields concatenates them. :func:`read_bag` opens ROS 1
bags and ROS 2 bags (MCAP or SQLite3) with rosbags' ``AnyReader``, reads the mapped topics
and resamples every channel onto one clock at ``rate_hz`` (zero-order hold: each frame
takes each topic's newest message at or before it), from the first instant every topic
has spoken to the last message. Message types the bag does not define (a ROS 2 SQLite3
bag has no definitions) come from the ``types`` given, as ``.msg`` texts by type name
(``reflex_msgs/msg/Hand``), registered with rosbags' typestore. rosbags is imported when a
bag is read (``slipkit[hardware]``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError, load_mapping, param, short_repr, validate

__all__ = [
    "ChannelMap",
    "BagMapping",
    "load_bag_mapping",
    "typestore",
    "read_bag",
    "BagData",
    "BagImportConfig",
]

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[(?:\d+|\*)\])*)$")
_INDEX = re.compile(r"\[(\d+|\*)\]")


@dataclass(frozen=True)
class ChannelMap:
    """One slipkit channel: ``scale * fields + offset`` of the messages on ``topic``."""

    name: str
    topic: str
    fields: tuple[str, ...]
    scale: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        if not self.topic.startswith("/"):
            raise ConfigError(f"channels.{self.name}.topic = {self.topic!r}: a topic starts with /")
        if not self.fields:
            raise ConfigError(f"channels.{self.name}.fields: name at least one field")
        for f in self.fields:
            if not all(_PART.match(p) for p in f.split(".")):
                raise ConfigError(
                    f"channels.{self.name}.fields: {short_repr(f)} is not a field path "
                    "(names joined by '.', each with optional [i] or [*])"
                )
        for key in ("scale", "offset"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"channels.{self.name}.{key} = {v!r}: must be a finite number")


@dataclass(frozen=True)
class BagMapping:
    """Topics to channels, and the frame rate the channels are resampled to."""

    rate_hz: float
    channels: tuple[ChannelMap, ...]

    def __post_init__(self) -> None:
        if isinstance(self.rate_hz, bool) or not (
            isinstance(self.rate_hz, (int, float)) and 1.0 <= self.rate_hz <= 10000.0
        ):
            raise ConfigError(f"rate_hz = {self.rate_hz!r} is out of range: allowed [1, 10000] Hz")
        if not self.channels:
            raise ConfigError("channels: map at least one channel")

    @property
    def topics(self) -> list[str]:
        return sorted({c.topic for c in self.channels})

    def channel(self, name: str) -> ChannelMap:
        for c in self.channels:
            if c.name == name:
                return c
        raise ConfigError(f"channels.{name}: not in the mapping")


def _channel(name: str, spec: Any) -> ChannelMap:
    if not isinstance(spec, Mapping):
        raise ConfigError(f"channels.{name} must be a mapping with topic and fields")
    unknown = sorted(set(spec) - {"topic", "fields", "scale", "offset"})
    if unknown:
        raise ConfigError(
            f"unknown field channels.{name}.{unknown[0]}; allowed: fields, offset, scale, topic"
        )
    fields = spec.get("fields", ())
    if isinstance(fields, str) or not all(isinstance(f, str) for f in fields):
        raise ConfigError(f"channels.{name}.fields must be a list of field paths")
    return ChannelMap(
        name,
        str(spec.get("topic", "")),
        tuple(fields),
        spec.get("scale", 1.0),
        spec.get("offset", 0.0),
    )


def load_bag_mapping(source: str | Path | Mapping[str, Any]) -> BagMapping:
    """A mapping file (or its parsed content), validated; errors name the field."""
    data = load_mapping(source) if isinstance(source, (str, Path)) else source
    unknown = sorted(set(data) - {"rate_hz", "channels"})
    if unknown:
        raise ConfigError(
            f"unknown field {unknown[0]!r} of a bag mapping; allowed: channels, rate_hz"
        )
    channels = data.get("channels")
    if not isinstance(channels, Mapping):
        raise ConfigError("channels must be a mapping of channel names to topic and fields")
    return BagMapping(
        data.get("rate_hz", 100.0), tuple(_channel(str(n), s) for n, s in channels.items())
    )


def typestore(types: Mapping[str, str] | None = None) -> Any:
    """rosbags' ROS 2 typestore with the message definitions ``types`` registered."""
    try:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    except ImportError as err:  # pragma: no cover - the extra is installed in dev
        raise ConfigError("bag import needs rosbags: pip install 'slipkit[hardware]'") from err
    store = get_typestore(Stores.ROS2_HUMBLE)
    add: dict[str, Any] = {}
    for name, text in (types or {}).items():
        add.update(get_types_from_msg(text, name))
    if add:
        store.register(add)
    return store


def _values(msg: Any, path: str, where: str) -> list[float]:
    items = [msg]
    for part in path.split("."):
        m = _PART.match(part)
        name, indices = m.group(1), _INDEX.findall(m.group(2))
        try:
            items = [getattr(x, name) for x in items]
        except AttributeError:
            raise ConfigError(f"{where}: the message has no field {name!r} ({path})") from None
        for idx in indices:
            try:
                items = (
                    [v for x in items for v in x] if idx == "*" else [x[int(idx)] for x in items]
                )
            except (IndexError, TypeError):
                raise ConfigError(f"{where}: {path}: index [{idx}] is out of range") from None
    out: list[float] = []
    for x in items:
        arr = np.asarray(x, dtype=float).ravel()  # bools, numbers and numeric arrays
        out.extend(arr.tolist())
    return out


@dataclass(frozen=True)
class BagData:
    """The channels of one bag on one clock: ``channels[name]`` is (frames, values)."""

    timestamps_s: np.ndarray
    channels: dict[str, np.ndarray]
    topics: dict[str, int]  # messages read per topic


def _read_topics(path: Path, mapping: BagMapping, store: Any):
    from rosbags.highlevel import AnyReader

    times: dict[str, list[int]] = {t: [] for t in mapping.topics}
    rows: dict[str, list[list[float]]] = {c.name: [] for c in mapping.channels}
    by_topic: dict[str, list[ChannelMap]] = {}
    for c in mapping.channels:
        by_topic.setdefault(c.topic, []).append(c)
    with AnyReader([path], default_typestore=store) as reader:
        connections = [x for x in reader.connections if x.topic in times]
        missing = sorted(set(times) - {x.topic for x in connections})
        if missing:
            raise ConfigError(f"bag {path.name}: no messages on topic {missing[0]} of the mapping")
        for conn, stamp, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, conn.msgtype)
            times[conn.topic].append(stamp)
            for c in by_topic[conn.topic]:
                where = f"bag {path.name}, channels.{c.name}"
                vals = [v for f in c.fields for v in _values(msg, f, where)]
                rows[c.name].append([c.scale * v + c.offset for v in vals])
    return times, rows


def read_bag(
    path: str | Path, mapping: BagMapping, types: Mapping[str, str] | None = None
) -> BagData:
    """The mapped channels of the bag at ``path`` (a ROS 1 ``.bag`` file or a ROS 2 bag
    folder), resampled to ``mapping.rate_hz``."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"bag {short_repr(str(path), 120)}: no such file or folder")
    times, rows = _read_topics(path, mapping, typestore(types))
    start = max(t[0] for t in times.values())
    end = max(t[-1] for t in times.values())
    step = 1e9 / mapping.rate_hz
    grid = start + np.arange(int((end - start) // step) + 1) * step
    channels: dict[str, np.ndarray] = {}
    for c in mapping.channels:
        lengths = {len(r) for r in rows[c.name]}
        if len(lengths) != 1:
            raise ConfigError(
                f"channels.{c.name}: messages on {c.topic} give {sorted(lengths)} values: "
                "a channel needs the same number in every message"
            )
        values = np.asarray(rows[c.name], dtype=float)
        idx = np.searchsorted(np.asarray(times[c.topic]), grid, side="right") - 1
        channels[c.name] = values[idx]
    counts = {t: len(v) for t, v in times.items()}
    return BagData((grid - grid[0]) * 1e-9, channels, counts)


@dataclass(frozen=True)
class BagImportConfig:
    """``slipkit import-bags``: bags (one per episode) through a mapping into a dataset."""

    bags: tuple[str, ...] = param((), doc="ROS 1 .bag files or ROS 2 bag folders, one per episode.")
    mapping: str = param(
        "", doc="The topics-to-channels file ('' = the robot's documented example)."
    )
    out: str = param("data/bags", doc="Dataset folder (LeRobot v3).")

    def __post_init__(self) -> None:
        validate(self)

    def check(self) -> None:
        if not self.bags:
            raise ConfigError("--bags: name at least one bag")
        if self.mapping:
            load_bag_mapping(self.mapping)
