"""The pivot gripper's safety supervisor: its guard and its safe action (close firmly).

:func:`supervised` wraps any pivot controller in a
:class:`~slipkit.core.supervisor.Supervisor` with a :class:`PivotGuard`, which refuses an
observation whose arm angle, finger position or dynamic channels are not finite or out of
range, whose taxel array has the wrong shape, in which no taxel can be trusted (every
taxel NaN, saturated, stuck or dead: :class:`~.health.TaxelHealth`), or which shows a risk
of dropping the object (no load on any valid taxel for ``contact_lost_frames`` frames
after contact). It re-sends the controller's last closing value every frame (a lost
command heals). The safe action closes the gripper (``close_position``, as hard as
possible) with the :class:`~slipkit.core.control.Fault` and a
:class:`~slipkit.core.control.Done`; the pivot episode runner keeps it closed and ends
the trial. Invalid single taxels are no fault: the controllers mask them. No MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate
from slipkit.core.control import Action, Done, Fault
from slipkit.core.supervisor import Supervisor, SupervisorConfig, Verdict
from slipkit.pivot.control.health import TaxelHealth, TaxelHealthConfig
from slipkit.pivot.interface import CLOSING_MAX, N_PADS, TAXEL_COLS, TAXEL_ROWS

__all__ = ["PivotGuardConfig", "PivotGuard", "supervised"]

_SHAPE = (N_PADS, TAXEL_ROWS, TAXEL_COLS)


@dataclass(frozen=True)
class PivotGuardConfig:
    """The pivot supervisor: what it refuses and how it closes."""

    supervisor: SupervisorConfig = param(SupervisorConfig(), doc="Stalls and deadlines.")
    health: TaxelHealthConfig = param(TaxelHealthConfig(), doc="Which taxels are valid.")
    max_abs_ee_angle_deg: float = param(
        360.0, unit="deg", gt=0.0, le=3600.0, doc="Arm angles beyond +- this are refused."
    )
    grip_margin_counts: float = param(
        10.0, ge=0.0, le=255.0, doc="Finger positions outside [-x, 255 + x] counts are refused."
    )
    max_dynamic: float = param(
        1e5, gt=0.0, le=1e9, doc="Dynamic readings outside [0, this] are refused."
    )
    contact_kpa: float = param(
        2.0,
        unit="kPa",
        ge=0.0,
        le=1000.0,
        doc="Drop risk: the valid taxels of both pads together read less than this ...",
    )
    contact_lost_frames: int = param(
        3, ge=1, le=1000, doc="... for this many frames in a row, after contact was made."
    )
    close_position: int = param(
        CLOSING_MAX, ge=0, le=CLOSING_MAX, doc="Closing value of the safe close (255: firmly)."
    )

    def __post_init__(self) -> None:
        validate(self)


class PivotGuard:
    """The pivot's checks of each observation and its safe action."""

    def __init__(self, config: PivotGuardConfig | None = None) -> None:
        self.config = config or PivotGuardConfig()
        self.health = TaxelHealth(self.config.health)
        self.reset()

    def reset(self) -> None:
        self.health.reset()
        self._touched = False
        self._no_contact = 0
        self._last: int | None = None

    def _scalars(self, obs) -> str:
        c = self.config
        a, g = obs.ee_angle_deg, obs.grip_closing
        if not _finite(a) or abs(a) > c.max_abs_ee_angle_deg:
            return f"ee_angle_deg = {a!r} is not in [-{c.max_abs_ee_angle_deg:g}, {c.max_abs_ee_angle_deg:g}]"
        lo, hi = -c.grip_margin_counts, CLOSING_MAX + c.grip_margin_counts
        if not _finite(g) or not lo <= g <= hi:
            return f"grip_closing = {g!r} is not in [{lo:g}, {hi:g}] counts"
        d = np.asarray(obs.dynamic, dtype=float)
        if (
            d.shape != (N_PADS,)
            or not np.all(np.isfinite(d))
            or d.min() < 0
            or d.max() > c.max_dynamic
        ):
            return f"dynamic = {np.round(d, 3).tolist()} is not {N_PADS} values in [0, {c.max_dynamic:g}]"
        return ""

    def check(self, obs) -> Verdict | None:
        taxels = np.asarray(obs.taxels_kpa)
        if taxels.shape != _SHAPE:
            return Verdict(f"taxels_kpa has shape {taxels.shape}, expected {_SHAPE}")
        problem = self._scalars(obs)
        if problem:
            return Verdict(problem)
        valid = self.health.update(taxels)
        if not valid.any():
            return Verdict("no valid taxel (every taxel NaN, saturated, stuck or dead)")
        load = float(np.sum(np.where(valid, taxels, 0.0)))
        if load >= self.config.contact_kpa:
            self._touched, self._no_contact = True, 0
        elif self._touched:
            self._no_contact += 1
            if self._no_contact >= self.config.contact_lost_frames:
                return Verdict(f"drop risk: no contact for {self._no_contact} frames")
        return None

    def outgoing(self, obs, action: Action[int]) -> Action[int]:
        """The controller's action, its last closing value re-sent when it has none (as a
        gripper driver writes its position register every cycle: a lost command heals)."""
        if action.command is not None:
            self._last = action.command
            return action
        if self._last is None or action.has(Fault):  # a controller's own fault: the runner closes
            return action
        return Action(self._last, action.events)

    def safe_action(self, obs, fault: Fault, latched: bool) -> Action[int]:
        t = fault.time_s
        return Action(self.config.close_position, (fault, Done(t)))


def supervised(controller, config: PivotGuardConfig | None = None) -> Supervisor:
    """``controller`` behind the pivot's safety supervisor."""
    config = config or PivotGuardConfig()
    return Supervisor(controller, PivotGuard(config), config.supervisor)


def _finite(x) -> bool:
    return isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(float(x))
