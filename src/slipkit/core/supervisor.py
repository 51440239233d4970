"""The safety supervisor between a controller and the robot (simulated or real).

:class:`Supervisor` wraps any controller of the protocol (:mod:`slipkit.core.control`) and
is itself one: each observation is first checked by the robot's :class:`Guard` (values not
finite or out of range, a dead sensor array, a detected risk of dropping the object), and
by the supervisor itself for stalled sensing (the time stamp has not advanced for
``stale_frames`` frames); then the controller steps, and an exception it raises, or a step
slower than ``deadline_s``, is a fault too. On a fault the guard's safe action goes to the
robot with a :class:`~slipkit.core.control.Fault` event whose reason starts with
``supervisor:``: the pivot gripper closes firmly, the hand holds or tightens.

A guard's verdict is latched (the controller is out for the rest of the trial: the pivot's
close) or transient (the hand holds while its sensing is bad and hands back control once
it is good again; one Fault event per episode of bad sensing). Controller exceptions and
missed deadlines always latch. Robot-free and MuJoCo-free: it runs on hardware as is.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

from slipkit.core.config import param, validate
from slipkit.core.control import Action, Fault

__all__ = ["SupervisorConfig", "Verdict", "Guard", "Supervisor", "SUPERVISOR_PREFIX"]

ObsT = TypeVar("ObsT")
CmdT = TypeVar("CmdT")

#: Every supervisor fault reason starts with this (the records tell them from a controller's).
SUPERVISOR_PREFIX = "supervisor: "


@dataclass(frozen=True)
class SupervisorConfig:
    """What the supervisor itself watches (the robot's guard watches the values)."""

    stale_frames: int = param(
        5,
        ge=1,
        le=10000,
        doc="Stalled sensing: the observation's time stamp has not advanced for this many "
        "frames in a row.",
    )
    deadline_s: float = param(
        0.0,
        unit="s",
        ge=0.0,
        le=10.0,
        doc="A controller step that takes longer (wall clock) misses its deadline; 0 = not "
        "checked (in simulation the world waits for the controller; on hardware: the period).",
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Verdict:
    """A guard's finding: the reason, and whether the controller is out for good."""

    reason: str
    latch: bool = True


class Guard(Protocol[ObsT, CmdT]):
    """The robot-specific part of a supervisor."""

    def reset(self) -> None:
        """A new trial."""

    def check(self, obs: ObsT) -> Verdict | None:
        """A fault in this observation, or None."""

    def outgoing(self, obs: ObsT, action: Action[CmdT]) -> Action[CmdT]:
        """The controller's action on a good observation as sent to the robot (a guard
        may re-send the last command when the controller has none: a lost command heals)."""

    def safe_action(self, obs: ObsT, fault: Fault, latched: bool) -> Action[CmdT]:
        """The safe action on a fault (``fault`` is in the returned events when new)."""


class Supervisor(Generic[ObsT, CmdT]):
    """A controller wrapped by the safety supervisor; it speaks the controller protocol.

    ``reset(*args)`` and ``diagnostics()`` are the controller's; :attr:`faults` lists the
    supervisor's Fault events of the trial.
    """

    def __init__(self, controller, guard: Guard, config: SupervisorConfig | None = None) -> None:
        self.controller = controller
        self.guard = guard
        self.config = config or SupervisorConfig()
        self.name = getattr(controller, "name", type(controller).__name__)
        self._clear()

    def _clear(self) -> None:
        self.faults: list[Fault] = []
        self.latched = False
        self._holding = False
        self._last_t = -math.inf
        self._stale = 0

    def reset(self, *args: Any, **kwargs: Any) -> None:
        self.controller.reset(*args, **kwargs)
        self.guard.reset()
        self._clear()

    def diagnostics(self) -> Any:
        return self.controller.diagnostics()

    def _stalled(self, obs) -> Verdict | None:
        t = getattr(obs, "time_s", math.nan)
        if not isinstance(t, (int, float)) or not math.isfinite(t):
            return Verdict(f"time stamp {t!r} is not a finite number")
        if t <= self._last_t:
            self._stale += 1
        else:
            self._stale, self._last_t = 0, float(t)
        if self._stale >= self.config.stale_frames:
            return Verdict(f"sensing stalled: no new frame for {self._stale} frames", latch=False)
        return None

    def _fault(self, obs, verdict: Verdict) -> Action:
        t = getattr(obs, "time_s", math.nan)
        t = float(t) if isinstance(t, (int, float)) else math.nan
        new = not self._holding or verdict.latch
        self.latched = self.latched or verdict.latch
        self._holding = True
        fault = Fault(t, SUPERVISOR_PREFIX + verdict.reason)
        if new:
            self.faults.append(fault)
        action = self.guard.safe_action(obs, fault, self.latched)
        return action if new else Action(action.command)

    def step(self, obs: ObsT) -> Action[CmdT]:
        if self.latched:
            return Action(self.guard.safe_action(obs, Fault(math.nan), True).command)
        verdict = self._stalled(obs) or self.guard.check(obs)
        if verdict is not None:
            return self._fault(obs, verdict)
        self._holding = False
        t0 = time.perf_counter()
        try:
            action = self.controller.step(obs)
        except Exception as err:  # any controller failure: the robot is made safe
            detail = " ".join(str(err).split())[:200]
            return self._fault(obs, Verdict(f"{self.name} raised {type(err).__name__}: {detail}"))
        elapsed = time.perf_counter() - t0
        deadline = self.config.deadline_s
        if deadline > 0.0 and elapsed > deadline:
            return self._fault(
                obs, Verdict(f"{self.name} missed its deadline ({elapsed:.3f} s > {deadline:g} s)")
            )
        return self.guard.outgoing(obs, action)
