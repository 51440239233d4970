"""The hand controllers' events (paper 001), carried by :class:`~slipkit.core.control.Action`.

Touch, slip, grip changes and the end of the classification grasp; a controller that cannot
act (no object between the fingers) reports :class:`~slipkit.core.control.Fault`, one that
has finished :class:`~slipkit.core.control.Done`. Episode runners read these, never a
controller's attributes.
"""

from __future__ import annotations

from dataclasses import dataclass

from slipkit.core.control import Done, Event, Fault

__all__ = ["Touched", "SlipDetected", "Tightened", "ProbeDone", "Done", "Fault"]


@dataclass(frozen=True)
class Touched(Event):
    """A grasping finger touched the object and stopped: ``rule`` says what saw it,
    ``pressure`` (a sensor crossed the touch threshold, the paper's rule) or ``load`` (the
    fallback: the motor load rose while the proximal encoder stood still)."""

    finger: int = 0
    rule: str = "pressure"


@dataclass(frozen=True)
class SlipDetected(Event):
    """The slip detector calls slip in this control period (``score`` above its threshold)."""

    score: float = 0.0


@dataclass(frozen=True)
class Tightened(Event):
    """The grip controller changed the grip in this control period (tightened or relaxed)."""


@dataclass(frozen=True)
class ProbeDone(Done):
    """The classification grasp finished; ``touch_failed``: no object between the fingers."""

    touch_failed: bool = False
