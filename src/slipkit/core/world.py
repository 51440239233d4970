"""The interface every world implements, simulated or real.

A world is stepped at a fixed control rate. ``step(command)`` applies one command for
one control period and returns what the robot's own sensors report; ground truth (the
simulator's knowledge, or an external measurement on hardware) is available separately
through :meth:`World.ground_truth` and is meant for labels and metrics only.
Controllers import this module, never MuJoCo.
"""

from __future__ import annotations

import abc
from typing import Any, Generic, TypeVar

ObsT = TypeVar("ObsT")
CmdT = TypeVar("CmdT")
TruthT = TypeVar("TruthT")

__all__ = ["World"]


class World(abc.ABC, Generic[ObsT, CmdT, TruthT]):
    """reset / step(command) -> observation, plus ground truth on the side."""

    #: Control period in seconds (one call to :meth:`step`).
    control_dt_s: float

    @abc.abstractmethod
    def reset(self, seed: int | None = None, **conditions: Any) -> ObsT:
        """Start a new episode (seeded) and return the first observation."""

    @abc.abstractmethod
    def step(self, command: CmdT | None = None) -> ObsT:
        """Apply ``command`` (None keeps the last one) for one control period."""

    @abc.abstractmethod
    def ground_truth(self) -> TruthT:
        """Quantities a real robot would not sense: for labels and metrics only."""

    def close(self) -> None:  # noqa: B027 - optional hook for hardware backends
        """Release resources (hardware connections); simulated worlds need nothing."""
