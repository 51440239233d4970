"""Touch detection of paper 001: close until a sensor exceeds 1.0, with a fallback.

"This is done by monitoring if the pressure values on any of the sensors exceed a
threshold of 1.0 (unitless) while the hand is closing on the object." Each grasping
finger closes at a fixed motor speed and stops as soon as one of its own (proximal, the
paper's working) sensors exceeds the threshold, so both fingers end at first contact.

The paper's rule never fires when the object meets a link where no sensor sees it (a large
box's far edge on the proximal link past its last sensor, or on the distal link, whose
sensors are not used). The fallback watches what every finger has besides its sensors: a
blocked proximal link stops its encoder while the motor keeps winding the tendon, and the
motor load climbs past the load of free closing. When the load exceeds
``fallback_load_n`` while the proximal encoder has moved less than
``stall_angle_rad`` over the last ``stall_window_s`` (and the link is short of
``fallback_max_angle_rad``, where a finger closing on nothing stops at its own limit), the
finger counts as touched and its target stops there (the finger keeps about that load,
below the tendon tension at which the distal link starts to curl).
The :class:`~.events.Touched` event says which rule fired. Pure numpy: runs against any
world or hardware that reports :class:`~slipkit.hand.interface.HandObservation`.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.control import Action, Done, Fault
from slipkit.hand.control.events import Touched
from slipkit.hand.control.health import PressureHealth
from slipkit.hand.interface import (
    CONTROL_DT_S,
    GRASP_FINGERS,
    N_FINGERS,
    N_PROXIMAL,
    HandCommand,
    HandObservation,
)

__all__ = ["TouchConfig", "TouchCloser", "TouchDiagnostics", "StallWatch"]


@dataclass(frozen=True)
class TouchConfig:
    """Closing until touch."""

    threshold: float = param(
        1.0, unit="counts", ge=0.0, le=1000.0, doc="Touch = a sensor value above this (paper: 1.0)."
    )
    close_speed_rad_s: float = param(
        5.0, unit="rad/s", gt=0.0, le=50.0, doc="Motor closing speed while searching for touch."
    )
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS,
        ge=0,
        le=N_FINGERS - 1,
        doc="The grasping fingers (the paper's two opposing fingers).",
    )
    use_distal: bool = param(False, doc="Also watch the distal sensors (the paper did not).")
    max_motor_rad: float = param(
        4.0, unit="rad", gt=0.0, le=10.0, doc="Give up (no object) at this motor position."
    )
    contact_preload_rad: float = param(
        0.03,
        unit="rad",
        ge=0.0,
        le=1.0,
        doc="Motor travel added at touch so the finger keeps resting on the object.",
    )

    fallback: bool = param(
        True, doc="Also stop on a blocked finger (motor load and encoder) no sensor sees."
    )
    fallback_load_n: float = param(
        15.0,
        unit="N",
        gt=0.0,
        le=1000.0,
        doc="Fallback: motor load above this (free closing at the default speed: about 6-7 N).",
    )
    stall_angle_rad: float = param(
        0.01, unit="rad", gt=0.0, le=1.0, doc="Fallback: encoder travel below this is a stall."
    )
    stall_window_s: float = param(
        0.04, unit="s", gt=0.0, le=1.0, doc="Fallback: the window the stall is measured over."
    )
    fallback_max_angle_rad: float = param(
        1.4,
        unit="rad",
        gt=0.0,
        le=3.0,
        doc="Fallback: a stall beyond this proximal angle is the finger's own limit (no object).",
    )

    def __post_init__(self) -> None:
        validate(self)
        if not self.fingers:
            raise ConfigError("touch.fingers must name at least one finger")


@dataclass(frozen=True)
class TouchDiagnostics:
    """Which grasping fingers touched, whether closing gave up, the motor targets, and per
    touched finger the rule that saw the touch (``pressure`` or ``load``)."""

    touched: tuple[int, ...]
    failed: bool
    targets_rad: tuple[float, ...]
    rules: tuple[str, ...] = ()


class StallWatch:
    """The touch fallback's test (see the module docstring): per finger, is the motor
    loaded past ``fallback_load_n`` while the proximal encoder stands still?"""

    def __init__(self, config: TouchConfig, dt_s: float = CONTROL_DT_S) -> None:
        self.config = config
        n = max(2, int(round(config.stall_window_s / dt_s)) + 1)
        self._angles: collections.deque = collections.deque(maxlen=n)

    def observe(self, obs: HandObservation) -> None:
        """Keep this period's encoder reading (call once per period)."""
        if obs.proximal_angle_rad is not None:
            self._angles.append(np.asarray(obs.proximal_angle_rad, float).copy())

    def blocked(self, obs: HandObservation, k: int) -> bool:
        """Finger ``k`` is blocked by something no sensor sees (short of its own limit)."""
        cfg = self.config
        if not cfg.fallback or len(self._angles) < self._angles.maxlen:
            return False
        load = float(np.asarray(obs.motor_load_n, float)[k])
        angles = np.asarray(self._angles, float)[:, k]
        if not (np.isfinite(load) and np.all(np.isfinite(angles))):
            return False
        travel = float(angles.max() - angles.min())
        return (
            load > cfg.fallback_load_n
            and travel < cfg.stall_angle_rad
            and float(angles[-1]) < cfg.fallback_max_angle_rad
        )


class TouchCloser:
    """Per-finger closing until touch: :meth:`step` per control period; the action carries
    :class:`~.events.Touched` per finger, then :class:`Done` (every grasping finger
    touched) or :class:`Fault` (a finger reached ``max_motor_rad``: no object)."""

    name = "touch"

    def __init__(self, config: TouchConfig | None = None, dt_s: float = CONTROL_DT_S) -> None:
        self.config = config or TouchConfig()
        self.dt_s = dt_s
        self.health = PressureHealth()
        self.reset()

    def reset(self) -> None:
        self._targets = np.zeros(N_FINGERS)
        self._touched = {k: False for k in self.config.fingers}
        self._rules: dict[int, str] = {}
        self._failed = False
        self._stall = StallWatch(self.config, self.dt_s)
        self.health.reset()

    def step(self, obs: HandObservation) -> Action[HandCommand]:
        """One control period: advance untouched fingers, stop touched ones."""
        cfg = self.config
        sensors = slice(None) if cfg.use_distal else slice(0, N_PROXIMAL)
        events: list = []
        was_failed = self._failed
        pressure = self.health.pressure(obs.pressure)  # NaN or saturated: not a touch
        self._stall.observe(obs)
        for k in cfg.fingers:
            if self._touched[k]:
                continue
            if float(np.max(pressure[k, sensors])) > cfg.threshold:
                self._touched[k] = True
                self._rules[k] = "pressure"
                self._targets[k] += cfg.contact_preload_rad
                events.append(Touched(obs.time_s, k, "pressure"))
            elif self._stall.blocked(obs, k):
                self._touched[k] = True
                self._rules[k] = "load"  # the target stays: the finger keeps this load
                events.append(Touched(obs.time_s, k, "load"))
            else:
                self._targets[k] = min(
                    cfg.max_motor_rad, self._targets[k] + cfg.close_speed_rad_s * self.dt_s
                )
                if self._targets[k] >= cfg.max_motor_rad:
                    self._failed = True
        if self._failed and not was_failed:
            events.append(Fault(obs.time_s, "a finger closed to max_motor_rad without touch"))
        elif not self._failed and events and all(self._touched.values()):
            events.append(Done(obs.time_s))
        return Action(HandCommand(motor_position_rad=tuple(self._targets)), tuple(events))

    def diagnostics(self) -> TouchDiagnostics:
        touched = tuple(k for k, v in self._touched.items() if v)
        return TouchDiagnostics(
            touched,
            self._failed,
            tuple(float(x) for x in self._targets),
            tuple(self._rules[k] for k in touched),
        )
