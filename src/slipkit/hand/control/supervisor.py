"""The hand's safety supervisor: its guard and its safe action (hold, tightened once).

:func:`supervised` wraps any hand controller in a
:class:`~slipkit.core.supervisor.Supervisor` with a :class:`HandGuard`. The guard refuses
an observation whose pressure array has the wrong shape or whose motor loads or positions
are not finite, and one in which no sensor of the grasping fingers can be trusted (every
one NaN, negative or saturated). Bad sensing is transient: the hand holds its last motor
targets, tightened once by ``tighten_rad`` when the fault starts, until sensing is good
again and the controller takes over. A controller exception or a missed deadline latches:
the hand holds for the rest of the phase. Invalid single sensors are no fault: the
controllers hold their last valid readings (:class:`~.health.PressureHealth`). A *dead*
grasping finger (no reading of it changes for ``dead_frames`` new frames while its motor is
loaded: a working barometer under load is never that still) leaves the controller
running but blind on that finger: the guard then lets it hold or tighten, never loosen
(its commands are kept at or above the grip of the moment the finger died, tightened once
by ``tighten_rad``), with one Fault event, until the finger's readings move again. No MuJoCo.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate
from slipkit.core.control import Action, Fault
from slipkit.core.supervisor import SUPERVISOR_PREFIX, Supervisor, SupervisorConfig, Verdict
from slipkit.hand.interface import (
    GRASP_FINGERS,
    MOTOR_MAX_RAD,
    N_FINGERS,
    N_SENSORS,
    HandCommand,
    HandObservation,
)

__all__ = ["HandGuardConfig", "HandGuard", "supervised"]


@dataclass(frozen=True)
class HandGuardConfig:
    """The hand supervisor: what it refuses and how it holds."""

    supervisor: SupervisorConfig = param(SupervisorConfig(), doc="Stalls and deadlines.")
    full_scale_counts: float = param(
        1000.0, unit="counts", gt=0.0, le=1e6, doc="Barometer readings at this are saturated."
    )
    max_motor_load_n: float = param(
        1e4, unit="N", gt=0.0, le=1e7, doc="Motor loads beyond this are refused."
    )
    tighten_rad: float = param(
        0.1,
        unit="rad",
        ge=0.0,
        le=2.0,
        doc="When a fault starts, the grasping fingers' motor targets close by this much.",
    )
    max_motor_rad: float = param(
        6.0, unit="rad", gt=0.0, le=MOTOR_MAX_RAD, doc="The tightening never goes beyond this."
    )
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="The grasping fingers."
    )
    dead_frames: int = param(
        25,
        ge=2,
        le=100_000,
        doc="A grasping finger none of whose readings changes for this many new frames (time "
        "stamp advanced) while its motor load is at least dead_load_n is dead: no loosening.",
    )
    dead_load_n: float = param(
        2.0,
        unit="N",
        ge=0.0,
        le=1e4,
        doc="The motor load above which a finger presses on something.",
    )

    def __post_init__(self) -> None:
        validate(self)


class HandGuard:
    """The hand's checks of each observation and its safe action."""

    def __init__(self, config: HandGuardConfig | None = None) -> None:
        self.config = config or HandGuardConfig()
        self.reset()

    def reset(self) -> None:
        self._targets: np.ndarray | None = None
        self._held: np.ndarray | None = None
        self._last_p: np.ndarray | None = None
        self._last_t = -np.inf
        self._still = np.zeros(N_FINGERS, dtype=int)
        self._dead: list[int] = []
        self._floor: np.ndarray | None = None

    def _watch_fingers(self, obs: HandObservation, p: np.ndarray) -> None:
        """Count, per grasping finger, the new frames in which none of its readings changed;
        the fingers dead now (still for ``dead_frames`` under load)."""
        c = self.config
        t = float(obs.time_s)
        if t > self._last_t:  # a repeated frame (stall, dropped frame) is no evidence
            if self._last_p is not None:
                same = np.all(p == self._last_p, axis=1)
                self._still = np.where(same, self._still + 1, 0)
            self._last_p, self._last_t = p.copy(), t
        load = np.asarray(obs.motor_load_n, dtype=float)
        self._dead = [
            f for f in c.fingers if self._still[f] >= c.dead_frames and load[f] >= c.dead_load_n
        ]

    def check(self, obs: HandObservation) -> Verdict | None:
        c = self.config
        p = np.asarray(obs.pressure, dtype=float)
        if p.shape != (N_FINGERS, N_SENSORS):
            return Verdict(f"pressure has shape {p.shape}, expected {(N_FINGERS, N_SENSORS)}")
        for name in ("motor_load_n", "motor_position_rad"):
            x = np.asarray(getattr(obs, name), dtype=float)
            if x.shape != (N_FINGERS,) or not np.all(np.isfinite(x)):
                return Verdict(f"{name} = {np.round(x, 3).tolist()} is not 3 finite values", False)
        if np.abs(np.asarray(obs.motor_load_n, dtype=float)).max() > c.max_motor_load_n:
            return Verdict(f"a motor load exceeds {c.max_motor_load_n:g} N", latch=False)
        used = p[list(c.fingers)]
        ok = np.isfinite(used) & (used >= 0.0) & (used < c.full_scale_counts)
        if not ok.any():
            return Verdict("no valid sensor on the grasping fingers", latch=False)
        self._held = None  # good sensing: the next fault tightens again
        self._watch_fingers(obs, p)
        return None

    def outgoing(self, obs: HandObservation, action: Action) -> Action:
        cmd = action.command
        if cmd is None or cmd.motor_position_rad is None:
            return action
        targets = np.asarray(cmd.motor_position_rad, dtype=float)
        if not self._dead:
            self._floor = None  # every finger senses again: the controller's grip as it is
            self._targets = targets
            return action
        events = action.events
        if self._floor is None:  # a finger just died: hold or tighten from here, never loosen
            c, f = self.config, list(self.config.fingers)
            base = targets if self._targets is None else np.maximum(targets, self._targets)
            self._floor = np.clip(base.copy(), 0.0, MOTOR_MAX_RAD)
            self._floor[f] = np.maximum(
                np.minimum(self._floor[f] + c.tighten_rad, c.max_motor_rad), self._floor[f]
            )
            dead = ", ".join(str(d) for d in self._dead)
            reason = (
                f"{SUPERVISOR_PREFIX}finger {dead} dead (no reading changed for "
                f"{c.dead_frames} frames under load): hold or tighten, no loosening"
            )
            events = (*events, Fault(float(obs.time_s), reason))
        f = list(self.config.fingers)
        self._targets = targets.copy()
        self._targets[f] = np.maximum(targets[f], self._floor[f])
        command = dataclasses.replace(
            cmd, motor_position_rad=tuple(float(x) for x in self._targets)
        )
        return Action(command, events)

    def safe_action(self, obs: HandObservation, fault: Fault, latched: bool) -> Action:
        """Hold the last targets, closed once by ``tighten_rad`` on the grasping fingers."""
        c = self.config
        if self._held is None:
            base = self._targets
            if base is None:  # nothing commanded yet: hold where the motors are
                base = np.nan_to_num(np.asarray(obs.motor_position_rad, dtype=float))
            held = np.clip(np.asarray(base, dtype=float).copy(), 0.0, MOTOR_MAX_RAD)
            f = list(c.fingers)
            held[f] = np.minimum(np.maximum(held[f], 0.0) + c.tighten_rad, c.max_motor_rad)
            held[f] = np.maximum(held[f], np.asarray(base, dtype=float)[f].clip(0, MOTOR_MAX_RAD))
            self._held = held
        command = HandCommand(motor_position_rad=tuple(float(x) for x in self._held))
        return Action(command, (fault,))


class _TruthForwardingSupervisor(Supervisor):
    """The supervisor of an evaluation device that is given the ground truth (the hold
    evaluation's oracle): the truth still reaches the wrapped controller."""

    def observe_truth(self, truth) -> None:
        self.controller.observe_truth(truth)


def supervised(controller, config: HandGuardConfig | None = None) -> Supervisor:
    """``controller`` behind the hand's safety supervisor (a controller that observes the
    ground truth keeps observing it through the supervisor)."""
    config = config or HandGuardConfig()
    cls = _TruthForwardingSupervisor if hasattr(controller, "observe_truth") else Supervisor
    return cls(controller, HandGuard(config), config.supervisor)
