"""The arm's own motion, for the pivot protocol: do not loosen the grip while the arm accelerates.

When the arm carries the object (the transport task), its acceleration loads the grasp with
the object's inertia: along the pads (a translational slide that touch can mistake for
rotation) and about the grasp (a torque that starts, speeds or stalls the pivot). A grip
loosened under that load is the wrong grip once the arm is steady again: loosened while the
load helps the turn, it lets the object slide out; loosened while the load holds the turn
back (deceleration), it races once the arm stops. :class:`ArmMotion` reads the arm's own
reported TCP acceleration (:attr:`~slipkit.pivot.interface.PivotObservation.tool_accel_m_s2`,
nothing about the object) and says whether the arm is steady: no acceleration above
``accel_threshold_m_s2`` over the last ``steady_s``. The protocol holds its grip (no
loosening, no search clock) while the arm is not steady; it loosens as before once it is.
An arm that does not move reports zero acceleration: steady all along, the protocol is
unchanged. No MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate

__all__ = ["ArmMotionConfig", "ArmMotion"]


@dataclass(frozen=True)
class ArmMotionConfig:
    """When the arm's own acceleration pauses the loosening of the grip."""

    enabled: bool = param(
        True, doc="Hold the grip (no loosening) while the arm accelerates or decelerates."
    )
    accel_threshold_m_s2: float = param(
        0.5,
        unit="m/s^2",
        gt=0.0,
        le=100.0,
        doc="TCP acceleration (magnitude) above which the arm counts as accelerating.",
    )
    steady_s: float = param(
        0.1,
        unit="s",
        ge=0.0,
        le=5.0,
        doc="The arm is steady this long after its acceleration last exceeded the threshold "
        "(the object's inertial swing settles).",
    )

    def __post_init__(self) -> None:
        validate(self)


class ArmMotion:
    """Stateful: :meth:`update` once per frame with the observation; :meth:`steady` after."""

    def __init__(self, config: ArmMotionConfig | None = None) -> None:
        self.config = config or ArmMotionConfig()
        self.reset()

    def reset(self) -> None:
        self.accel_m_s2 = 0.0
        self.t_last_accel = -math.inf
        self.unsteady_s = 0.0  # time the arm was not steady so far (s)
        #: the last time the arm became steady again after it was not (-inf: never)
        self.t_resumed = -math.inf
        self._resume_pressure = math.nan
        self._t = math.nan
        self._steady = True

    def update(self, obs) -> None:
        """Read the arm's reported TCP acceleration (an observation without it, or with a
        non-finite one, reads as a still arm)."""
        t = float(obs.time_s)
        accel = np.asarray(getattr(obs, "tool_accel_m_s2", np.zeros(3)), dtype=float)
        a = float(np.linalg.norm(accel)) if accel.size and np.all(np.isfinite(accel)) else 0.0
        self.accel_m_s2 = a
        if a > self.config.accel_threshold_m_s2:
            self.t_last_accel = t
        if math.isfinite(self._t) and not self._steady:
            self.unsteady_s += t - self._t
        self._t = t
        steady = self.steady(t)
        if steady and not self._steady:
            self.t_resumed = t
            self._resume_pressure = math.nan
        self._steady = steady

    def steady(self, t: float) -> bool:
        """True unless the arm accelerated within ``steady_s`` before ``t`` (always True
        when disabled)."""
        c = self.config
        return not c.enabled or t - self.t_last_accel > c.steady_s + 1e-9

    def delay_reference(
        self, t: float, pressure: float, t_open: float, hold_pressure: float
    ) -> tuple[float, float]:
        """Where the protocol's online loop-delay measurement starts: (time, total taxel
        pressure) of the opening, or of the frame the loosening resumed when the arm became
        steady after the opening (the loosening of the first frames, before the arm's
        acceleration was reported, is then in the reference pressure too). Call it every
        frame until the delay is measured."""
        if not self.t_resumed > t_open:
            return t_open, hold_pressure
        if math.isnan(self._resume_pressure) and t >= self.t_resumed:
            self._resume_pressure = pressure
        return self.t_resumed, self._resume_pressure
