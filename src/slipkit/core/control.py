"""How every controller speaks: ``step(obs) -> Action``, typed events, ``diagnostics()``.

A controller's :class:`Action` carries the command for the robot (or None: keep the last
one) and the events of this step (the pivot controller opened, re-closed, started a
correction; the hand detected touch or slip; a fault). Episode runners read the events and
the :meth:`Controller.diagnostics` dataclass, never a controller's private attributes.
Each robot declares its own event classes (subclasses of :class:`Event`) next to its
controllers. MuJoCo-free and torch-free.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

__all__ = ["Event", "Fault", "Done", "Action", "Controller", "first_event"]

CmdT = TypeVar("CmdT")
ObsT = TypeVar("ObsT")
E = TypeVar("E", bound="Event")


@dataclass(frozen=True)
class Event:
    """Something a controller did or saw, at ``time_s`` (the observation's time)."""

    time_s: float


@dataclass(frozen=True)
class Fault(Event):
    """The controller (or a supervisor around it) could not act normally."""

    reason: str = ""


@dataclass(frozen=True)
class Done(Event):
    """The controller will not move the object any more: the trial may end."""


@dataclass(frozen=True)
class Action(Generic[CmdT]):
    """One step's output: the command (None: unchanged) and what happened."""

    command: CmdT | None = None
    events: tuple[Event, ...] = ()

    def has(self, kind: type[Event]) -> bool:
        return any(isinstance(e, kind) for e in self.events)


def first_event(events, kind: type[E]) -> E | None:
    """The first event of class ``kind`` in an iterable of events, or None."""
    for e in events:
        if isinstance(e, kind):
            return e
    return None


@runtime_checkable
class Controller(Protocol[ObsT, CmdT]):
    """What an episode runner needs from a controller."""

    name: str

    def step(self, obs: ObsT) -> Action[CmdT]:
        """One observation in, one :class:`Action` out."""
        ...

    def diagnostics(self) -> Any:
        """A dataclass of what the controller knows about the trial, for the record."""
        ...
