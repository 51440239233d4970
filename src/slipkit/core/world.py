"""The interface every world implements, simulated or real, and the MuJoCo base.

A world is stepped at a fixed control rate. ``step(command)`` applies one command for
one control period and returns what the robot's own sensors report; ground truth (the
simulator's knowledge, or an external measurement on hardware) is available separately
through :meth:`World.ground_truth` and is meant for labels and metrics only.
Controllers import neither this module's MuJoCo part nor MuJoCo itself: :class:`World`
is abstract and MuJoCo-free, :class:`MujocoWorld` imports MuJoCo only when it compiles.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

import numpy as np

ObsT = TypeVar("ObsT")
CmdT = TypeVar("CmdT")
TruthT = TypeVar("TruthT")

__all__ = ["World", "MujocoWorld", "DropTimer"]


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


class DropTimer:
    """Dropped = no contact for ``no_contact_s`` in a row, or slid further than ``far_mm``.

    Once dropped, always dropped (until :meth:`reset`). Both worlds use the same rule.
    """

    def __init__(self, far_mm: float, no_contact_s: float = 0.1) -> None:
        self.far_mm = float(far_mm)
        self.no_contact_s = float(no_contact_s)
        self.reset()

    def reset(self) -> None:
        self.without_contact_s = 0.0
        self.dropped = False

    def update(self, in_contact: bool, slid_mm: float, dt_s: float) -> bool:
        """One control period; returns whether the object counts as dropped."""
        self.without_contact_s = 0.0 if in_contact else self.without_contact_s + dt_s
        if self.without_contact_s >= self.no_contact_s or slid_mm > self.far_mm:
            self.dropped = True
        return self.dropped


class MujocoWorld(World[ObsT, CmdT, TruthT]):
    """A world whose physics is one MuJoCo model, compiled once per object.

    Owns what every simulated world repeats: compile-once (the same key only resets the
    data), the compiled ``model`` / ``data``, pinning the object's free joint during grasp
    formation, and the :class:`DropTimer`. Subclasses implement :meth:`_build_xml` and
    :meth:`_on_compiled` (read ids and addresses) and call :meth:`_ensure_model`.
    """

    def __init__(self, drop_distance_mm: float) -> None:
        self._model = None
        self._data = None
        self._model_key: Hashable | None = None
        self._pin_qadr = -1
        self._pin_dadr = -1
        self._pinned_qpos: np.ndarray | None = None
        self.drop = DropTimer(drop_distance_mm)

    # ------------------------------------------------------------------ model
    @abc.abstractmethod
    def _build_xml(self, key: Any) -> str:
        """MJCF text of the world for ``key`` (the object spec)."""

    @abc.abstractmethod
    def _on_compiled(self) -> None:
        """Read the new model's ids and addresses (called after each compilation)."""

    def _ensure_model(self, key: Hashable, build_xml: Callable[[], str] | None = None) -> bool:
        """The model for ``key``: reset the data if it is the current one, else compile.

        Returns True when a model was compiled (then :meth:`_on_compiled` has run).
        """
        import mujoco

        if self._model is not None and self._model_key == key:
            mujoco.mj_resetData(self._model, self._data)
            return False
        xml = build_xml() if build_xml is not None else self._build_xml(key)
        self._model = mujoco.MjModel.from_xml_string(xml)
        self._model_key = key
        self._data = mujoco.MjData(self._model)
        self._on_compiled()
        return True

    @property
    def model(self):
        """The compiled MuJoCo model of the current episode (viewers, benchmarks)."""
        return self._model

    @property
    def data(self):
        """The MuJoCo data of the current episode."""
        return self._data

    # ------------------------------------------------------------------ pinning
    def _set_pin_joint(self, joint_name: str) -> None:
        """The free joint that :meth:`_pin` holds (call from :meth:`_on_compiled`)."""
        joint = self._model.joint(joint_name)
        self._pin_qadr = int(joint.qposadr[0])
        self._pin_dadr = int(joint.dofadr[0])

    def _capture_pin(self) -> None:
        """Remember the object's current pose as the one :meth:`_pin` restores."""
        q = self._pin_qadr
        self._pinned_qpos = self._data.qpos[q : q + 7].copy()

    def _pin(self) -> None:
        """Hold the object at the captured pose, at rest (grasp formation)."""
        q, v = self._pin_qadr, self._pin_dadr
        self._data.qpos[q : q + 7] = self._pinned_qpos
        self._data.qvel[v : v + 6] = 0.0
