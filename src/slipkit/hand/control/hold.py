"""Slip detection and grip control as one controller (paper 001, after touch).

A :class:`HoldController` pairs a slip detector (:mod:`.slip_detection`) with a grip rule
(:mod:`.grip`): each control period the detector sees the observation and the grip rule's
own efference copy (whether its last command changed the grip: ``stepping``), the grip
rule reacts to the call; while a rule with ``relaxing`` relaxes (the arm still), its own
:meth:`call_threshold` (lower) decides the call. The action
carries :class:`~.events.SlipDetected` while slip is called and :class:`~.events.Tightened`
while the grip changes; invalid readings (NaN, saturated) are held at their last valid
value (:class:`~.health.PressureHealth`); :meth:`HoldController.diagnostics` gives the detector's score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.control import Action
from slipkit.hand.control.events import SlipDetected, Tightened
from slipkit.hand.control.health import PressureHealth
from slipkit.hand.control.slip_detection import SlipDetector
from slipkit.hand.interface import CONTROL_DT_S, HandCommand, HandObservation

__all__ = ["HoldController", "HoldDiagnostics"]


@dataclass(frozen=True)
class HoldDiagnostics:
    """This control period: the detector's score and call, the grip rule's state."""

    detector: str
    grip: str
    score: float
    slip: bool
    tightening: bool
    targets_rad: tuple[float, ...]


class HoldController:
    """A slip detector driving a grip rule (``PaperGrip``, ``MinimalForceStabiliser``)."""

    def __init__(self, detector: SlipDetector, grip, dt_s: float = CONTROL_DT_S) -> None:
        self.detector = detector
        self.grip = grip
        self.dt_s = dt_s
        self.name = f"{detector.name}+{grip.name}"
        self.health = PressureHealth()
        self._slip = False
        self._targets = np.asarray(grip.targets, float).copy()

    def reset(self, targets) -> None:
        """A new hold from motor targets ``targets`` (the touch grip)."""
        self.detector.reset()
        self.grip.reset(targets)
        self.health.reset()
        self._slip = False
        self._targets = np.asarray(targets, float).copy()

    def step(self, obs: HandObservation) -> Action[HandCommand]:
        pressure = self.health.pressure(obs.pressure)  # invalid readings: last valid ones
        load = self.health.load(obs.motor_load_n)
        self.detector.observe_context(
            obs.motor_position_rad, bool(obs.arm_moving), obs.arm_position_m
        )
        # the efference copy: did the last command change the grip (as in the recordings
        # the detectors learn from; not the rule's state, which stays "tightening" while it
        # waits to relax)
        self._slip = bool(self.detector.update(pressure, load, self.grip.stepping))
        listening = getattr(self.grip, "listening", getattr(self.grip, "relaxing", False))
        if not self._slip and listening and not obs.arm_moving:
            # relaxing with the arm still: the rule's own (lower) bar for a call
            bar = self.grip.call_threshold(float(self.detector.threshold))
            self._slip = float(self.detector.score) > bar
        self._targets = self.grip.update(self._slip, self.dt_s, bool(obs.arm_moving), load)
        events: list = []
        if self._slip:
            events.append(SlipDetected(obs.time_s, float(self.detector.score)))
        if self.grip.tightening:
            events.append(Tightened(obs.time_s))
        return Action(HandCommand(motor_position_rad=tuple(self._targets)), tuple(events))

    def diagnostics(self) -> HoldDiagnostics:
        return HoldDiagnostics(
            self.detector.name,
            self.grip.name,
            float(self.detector.score),
            self._slip,
            bool(self.grip.tightening),
            tuple(float(x) for x in self._targets),
        )
