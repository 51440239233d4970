"""The hand's safety supervisor: its guard and its safe action (hold, tightened once).

:func:`supervised` wraps any hand controller in a
:class:`~slipkit.core.supervisor.Supervisor` with a :class:`HandGuard`. The guard refuses
an observation whose pressure array has the wrong shape or whose motor loads or positions
are not finite, and one in which no sensor of the grasping fingers can be trusted (every
one NaN, negative or saturated). Bad sensing is transient: the hand holds its last motor
targets, tightened once by ``tighten_rad`` when the fault starts, until sensing is good
again and the controller takes over. A controller exception or a missed deadline latches:
the hand holds for the rest of the phase. Invalid single sensors are no fault: the
controllers hold their last valid readings (:class:`~.health.PressureHealth`). No MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate
from slipkit.core.control import Action, Fault
from slipkit.core.supervisor import Supervisor, SupervisorConfig, Verdict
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
        return None

    def outgoing(self, obs: HandObservation, action: Action) -> Action:
        cmd = action.command
        if cmd is not None and cmd.motor_position_rad is not None:
            self._targets = np.asarray(cmd.motor_position_rad, dtype=float)
        return action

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
