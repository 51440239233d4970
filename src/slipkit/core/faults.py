"""Fault injection as world configuration: sensor and command faults of a robot.

A world config holds ``injected_faults: tuple[FaultSpec, ...]``; the world builds one
:class:`FaultLayer` per episode and applies it to every observation after the world has
computed it (:meth:`FaultLayer.observe`) and to every command before it enters the
command-latency queue (:meth:`FaultLayer.command`). Nothing in the physics changes: the
layer is what a broken sensor, a flaky bus or a loaded controller PC does to the data.

Kinds (:data:`FAULT_KINDS`), active from ``start_s`` for ``duration_s`` (0: to the end):

* ``dead``: the chosen sensors read 0 (``group``: one pad or finger, or all; ``fraction``
  of its sensors, chosen from the episode seed: 1.0 = a dead pad or finger);
* ``nan``: the chosen sensors read NaN (a burst when ``duration_s`` is short);
* ``stuck``: the chosen sensors keep the value they had when the fault started;
* ``saturated``: the chosen sensors read the sensor's full scale;
* ``stall``: sensing stalls: the last observation is delivered again (same time stamp);
* ``drop_frames``: each frame is lost with ``probability`` (the previous one repeats);
* ``latency``: commands sent in the window take ``latency_s`` longer to act;
* ``command_loss``: commands sent in the window are lost with ``probability``.

MuJoCo-free, robot-free: a robot names the observation field that holds its sensor array
(``taxels_kpa`` of the pivot, ``pressure`` of the hand) and its full scale.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError, param, validate

__all__ = ["FAULT_KINDS", "SENSOR_FAULTS", "FaultSpec", "FaultCase", "FaultLayer", "fault_label"]

#: Every kind of injected fault.
FAULT_KINDS: tuple[str, ...] = (
    "dead",
    "nan",
    "stuck",
    "saturated",
    "stall",
    "drop_frames",
    "latency",
    "command_loss",
)
#: The kinds that change the sensor array's values.
SENSOR_FAULTS: tuple[str, ...] = ("dead", "nan", "stuck", "saturated")
_SEED_SALT = 0x0FA17


@dataclass(frozen=True)
class FaultSpec:
    """One injected fault (see the module docstring for the kinds)."""

    kind: str = param("dead", choices=FAULT_KINDS, doc="What goes wrong.")
    start_s: float = param(
        0.0, unit="s", ge=0.0, le=3600.0, doc="From this episode time (observation time)."
    )
    duration_s: float = param(
        0.0, unit="s", ge=0.0, le=3600.0, doc="For this long (0 = to the end of the episode)."
    )
    group: int = param(
        -1, ge=-1, le=63, doc="Sensor group affected: a pad (pivot) or finger (hand); -1 = all."
    )
    fraction: float = param(
        1.0,
        gt=0.0,
        le=1.0,
        doc="Share of the group's sensors affected, chosen from the episode seed (1 = all).",
    )
    probability: float = param(
        1.0, gt=0.0, le=1.0, doc="drop_frames / command_loss: chance per frame / per command."
    )
    latency_s: float = param(
        0.05, unit="s", ge=0.0, le=1.0, doc="latency: extra delay of the commands sent."
    )

    def __post_init__(self) -> None:
        validate(self)

    def active(self, t: float) -> bool:
        """Whether the fault acts at episode time ``t`` (s)."""
        if t < self.start_s - 1e-9:
            return False
        return self.duration_s == 0.0 or t < self.start_s + self.duration_s - 1e-9


@dataclass(frozen=True)
class FaultCase:
    """One condition of a fault evaluation: a name and the faults injected (none: the
    fault-free run)."""

    name: str = param("none", doc="The case's name in the report.")
    faults: tuple[FaultSpec, ...] = param((), doc="Injected faults (none: fault-free).")

    def __post_init__(self) -> None:
        validate(self)
        if not self.name or len(self.name) > 60:
            raise ConfigError(f"case name {self.name!r} must have 1 to 60 characters")


def fault_label(spec: FaultSpec) -> str:
    """A short readable name: ``dead pad 0 10% from 0.4 s``."""
    what = {
        "dead": "dead",
        "nan": "NaN",
        "stuck": "stuck",
        "saturated": "saturated",
        "stall": "stall",
        "drop_frames": "dropped frames",
        "latency": "latency",
        "command_loss": "command loss",
    }[spec.kind]
    parts = [what]
    if spec.kind in SENSOR_FAULTS:
        parts.append("all" if spec.group < 0 else f"group {spec.group}")
        if spec.fraction < 1.0:
            parts.append(f"{spec.fraction:.0%}")
    if spec.kind in ("drop_frames", "command_loss") and spec.probability < 1.0:
        parts.append(f"p={spec.probability:g}")
    if spec.kind == "latency":
        parts.append(f"+{spec.latency_s * 1e3:.0f} ms")
    parts.append(f"from {spec.start_s:g} s")
    if spec.duration_s:
        parts.append(f"for {spec.duration_s * 1e3:.0f} ms")
    return " ".join(parts)


class FaultLayer:
    """The faults of one episode, applied to observations and commands.

    Args:
        faults: the world config's ``injected_faults``.
        field: the observation field holding the sensor array, shape (groups, ...).
        shape: that array's shape.
        full_scale: the sensors' saturation value.
        seed: the episode seed (the affected sensors and the random losses derive from it,
            in a stream of their own: the world's noise is unchanged by injected faults).
    """

    def __init__(
        self,
        faults: tuple[FaultSpec, ...],
        field: str,
        shape: tuple[int, ...],
        full_scale: float,
        seed: int | None,
    ) -> None:
        self.faults = tuple(faults)
        self.field = field
        self.shape = tuple(shape)
        self.full_scale = float(full_scale)
        rng = np.random.default_rng(None if seed is None else [int(seed), _SEED_SALT])
        self._masks = [self._choose(f, rng) for f in self.faults]
        self._rng = rng
        self._stuck: list[np.ndarray | None] = [None] * len(self.faults)
        self._last: Any = None
        for f in self.faults:
            if f.kind in SENSOR_FAULTS and f.group >= self.shape[0]:
                raise ConfigError(
                    f"injected_faults: group = {f.group} is out of range: allowed "
                    f"[-1, {self.shape[0] - 1}] for {self.field} of shape {self.shape}"
                )

    def _choose(self, f: FaultSpec, rng: np.random.Generator) -> np.ndarray:
        mask = np.zeros(self.shape, dtype=bool)
        if f.kind not in SENSOR_FAULTS:
            return mask
        groups = range(self.shape[0]) if f.group < 0 else [f.group]
        for g in groups:
            if g >= self.shape[0]:
                continue
            n = int(np.prod(self.shape[1:]))
            k = max(1, int(round(f.fraction * n)))
            flat = np.zeros(n, dtype=bool)
            flat[rng.choice(n, size=k, replace=False)] = True
            mask[g] = flat.reshape(self.shape[1:])
        return mask

    @property
    def empty(self) -> bool:
        return not self.faults

    # ------------------------------------------------------------------ observations
    def observe(self, obs: Any) -> Any:
        """The observation as the faulty robot delivers it (``obs.time_s`` is the clock)."""
        if not self.faults:
            return obs
        t = float(obs.time_s)
        for f in self.faults:
            if not f.active(t) or self._last is None:
                continue
            if f.kind == "stall" or (
                f.kind == "drop_frames" and self._rng.random() < f.probability
            ):
                return self._last
        values = getattr(obs, self.field)
        out = None
        for i, f in enumerate(self.faults):
            if f.kind not in SENSOR_FAULTS or not f.active(t):
                continue
            if out is None:
                out = np.array(values, dtype=float, copy=True)
            mask = self._masks[i]
            if f.kind == "dead":
                out[mask] = 0.0
            elif f.kind == "nan":
                out[mask] = math.nan
            elif f.kind == "saturated":
                out[mask] = self.full_scale
            else:  # stuck: the value at the fault's start
                if self._stuck[i] is None:
                    self._stuck[i] = out[mask].copy()
                out[mask] = self._stuck[i]
        if out is not None:
            obs = dataclasses.replace(obs, **{self.field: out})
        self._last = obs
        return obs

    # ------------------------------------------------------------------ commands
    def command(self, t: float, command: Any) -> tuple[Any, float]:
        """``(command or None if lost, extra latency s)`` for a command sent at time ``t``."""
        extra = 0.0
        for f in self.faults:
            if not f.active(t):
                continue
            if f.kind == "command_loss" and self._rng.random() < f.probability:
                return None, 0.0
            if f.kind == "latency":
                extra += f.latency_s
        return command, extra
