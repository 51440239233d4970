"""The pivot protocol every paper-000 controller runs, its events and its diagnostics.

Hold, open the gripper slightly so the object slips under gravity (opening one more count
if touch sees no turn: the start assist), and re-close at the moment the controller's
rule (:meth:`PivotController.should_close`) says the object will come to rest at the
target. :meth:`PivotController.step` returns a :class:`~slipkit.core.control.Action`
whose command is the gripper closing value (or None: unchanged) and whose events say
what happened: :class:`Opened`, :class:`Loosened`, :class:`Reclosed`,
:class:`CorrectionStarted`, :class:`~slipkit.core.control.Done`, and
:class:`~slipkit.core.control.Fault` when a controller cannot act normally (the model
controllers on a non-finite prediction: they re-close, the safe action).
:meth:`PivotController.diagnostics` returns a :class:`PivotDiagnostics` for the record.

Observations are :class:`~slipkit.pivot.interface.PivotObservation`-like objects
(taxels_kpa, dynamic, ee_angle_deg, grip_closing, time_s). No MuJoCo, no torch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate
from slipkit.core.control import Action, Done, Event
from slipkit.pivot.control.estimation import StripeTemplateMatcher, TactileAngleTracker
from slipkit.pivot.control.health import TaxelHealth, TaxelHealthConfig
from slipkit.pivot.interface import CLOSING_MAX

__all__ = [
    "PivotProtocol",
    "Opened",
    "Loosened",
    "Reclosed",
    "CorrectionStarted",
    "CorrectionRecord",
    "PivotDiagnostics",
    "PivotController",
]

_MATCHER: StripeTemplateMatcher | None = None


def _matcher() -> StripeTemplateMatcher:
    global _MATCHER
    if _MATCHER is None:
        _MATCHER = StripeTemplateMatcher()
    return _MATCHER


@dataclass(frozen=True)
class Opened(Event):
    """The slight opening of the protocol: the slip may start."""

    position: int


@dataclass(frozen=True)
class Loosened(Event):
    """One count looser: touch saw too little turn (start assist, or in a correction)."""

    position: int


@dataclass(frozen=True)
class Reclosed(Event):
    """A re-close command.

    ``estimate_deg`` is the touch estimate of the angle at the command, ``prediction`` the
    model's last prediction (20 angles, deg) at the command, or None without a model.
    """

    position: int
    estimate_deg: float
    prediction: tuple[float, ...] | None = None


@dataclass(frozen=True)
class CorrectionStarted(Event):
    """A correction opens the grip again: the touch estimate at rest is short of the target."""

    position: int
    rest_estimate_deg: float


@dataclass(frozen=True)
class CorrectionRecord:
    """What touch saw at a correction's re-close command."""

    t_s: float
    estimate_deg: float
    speed_deg_s: float
    lead_s: float
    loosened_counts: int


@dataclass(frozen=True)
class PivotDiagnostics:
    """What a pivot controller knows about its trial (touch and its own commands only)."""

    phase: str
    estimate_deg: float
    t_open: float
    t_close: float
    angle_at_close_deg: float
    extra_counts: int
    response_delay_s: float
    corrections: int = 0
    rest_estimates_deg: tuple[float, ...] = ()
    correction_log: tuple[CorrectionRecord, ...] = ()


@dataclass(frozen=True)
class PivotProtocol:
    """What every pivot controller does around its re-close rule."""

    hold_s: float = param(0.2, unit="s", ge=0.0, le=10.0, doc="Firm hold before the opening.")
    start_check_s: float = param(
        0.6,
        unit="s",
        gt=0.0,
        le=10.0,
        doc="If touch sees less than start_min_deg of turn by then, open one count more.",
    )
    start_min_deg: float = param(
        3.0, unit="deg", gt=0.0, le=45.0, doc="Turn that counts as a started slip."
    )
    max_extra_counts: int = param(3, ge=0, le=20, doc="Extra opening counts at most.")
    max_slip_s: float = param(
        4.0, unit="s", gt=0.1, le=30.0, doc="Re-close anyway after this long."
    )
    close_position: int = param(
        CLOSING_MAX,
        ge=0,
        le=CLOSING_MAX,
        doc="Closing value of the re-close (255: as hard as possible).",
    )

    def __post_init__(self) -> None:
        validate(self)


class PivotController:
    """Base: the protocol; subclasses implement :meth:`should_close`.

    Phases: ``hold`` -> ``slip`` (after :class:`Opened`) -> ``closed`` (after
    :class:`Reclosed` and :class:`~slipkit.core.control.Done`), or ``fault`` (a model
    controller's re-close with :class:`~slipkit.core.control.Fault`).
    """

    name = "base"

    def __init__(
        self, protocol: PivotProtocol | None = None, health: TaxelHealthConfig | None = None
    ) -> None:
        self.protocol = protocol or PivotProtocol()
        self.health = TaxelHealth(health)

    def reset(self, target_deg: float, initial_deg: float, open_position: int) -> None:
        """Start a trial: target angle, the known start angle, the slight opening's g."""
        self.target_deg = float(target_deg)
        self.tracker = TactileAngleTracker(initial_deg, estimator=_matcher())
        self.open_position = int(open_position)
        self.phase = "hold"
        self.t_open = math.nan
        self.t_close = math.nan
        self.angle_at_close = math.nan
        self.extra_counts = 0
        self._last_check = 0.0
        self._angle_at_check = initial_deg
        self.estimate_deg = initial_deg
        self._hold_pressure = math.nan
        self.response_delay_s = math.nan
        self.last_prediction: np.ndarray | None = None
        self.health.reset()
        self.taxels = np.zeros(0)
        self.dynamic = np.zeros(2)

    def sense(self, obs) -> np.ndarray:
        """Read touch from one frame: invalid taxels masked and repaired from the other pad
        (:class:`~.health.TaxelHealth`), non-finite dynamic values as 0, the touch estimate
        updated; returns the repaired taxel image (also :attr:`taxels`)."""
        self.taxels = self.health.repaired(obs.taxels_kpa)
        dyn = np.asarray(obs.dynamic, dtype=float)
        self.dynamic = np.where(np.isfinite(dyn), dyn, 0.0)
        self.estimate_deg = self.tracker.update(self.taxels, obs.ee_angle_deg)
        return self.taxels

    def diagnostics(self) -> PivotDiagnostics:
        return PivotDiagnostics(
            phase=self.phase,
            estimate_deg=self.estimate_deg,
            t_open=self.t_open,
            t_close=self.t_close,
            angle_at_close_deg=self.angle_at_close,
            extra_counts=self.extra_counts,
            response_delay_s=self.response_delay_s,
        )

    def _reclosed(self, t: float) -> Reclosed:
        v = self.last_prediction
        pred = None if v is None else tuple(np.asarray(v).tolist())
        return Reclosed(t, self.protocol.close_position, self.estimate_deg, pred)

    def _measure_delay(self, t: float, pressure: float) -> None:
        # the loop's own latency, measured online: from the opening command to the first
        # frame whose total pressure shows the grip loosening
        if (
            self.phase == "slip"
            and math.isnan(self.response_delay_s)
            and pressure < 0.9 * self._hold_pressure
        ):
            self.response_delay_s = t - self.t_open

    def step(self, obs) -> Action[int]:
        """One 100 Hz observation in, a gripper closing value (or None) and events out."""
        pressure = float(np.sum(self.sense(obs)))
        p = self.protocol
        t = obs.time_s
        self._measure_delay(t, pressure)
        if self.phase == "hold":
            self._hold_pressure = pressure
            if t >= p.hold_s:
                self.phase, self.t_open = "slip", t
                self._last_check, self._angle_at_check = t, self.estimate_deg
                return Action(self.open_position, (Opened(t, self.open_position),))
            return Action()
        if self.phase != "slip":
            return Action()
        if self.should_close(obs, t - self.t_open) or t - self.t_open >= p.max_slip_s:
            self.phase, self.t_close, self.angle_at_close = "closed", t, self.estimate_deg
            return Action(p.close_position, (self._reclosed(t), Done(t)))
        if t - self._last_check >= p.start_check_s:
            turned = self.estimate_deg - self._angle_at_check
            self._last_check, self._angle_at_check = t, self.estimate_deg
            if turned < p.start_min_deg and self.extra_counts < p.max_extra_counts:
                self.extra_counts += 1
                self.open_position -= 1
                return Action(self.open_position, (Loosened(t, self.open_position),))
        return Action()

    def should_close(self, obs, t_since_open: float) -> bool:
        raise NotImplementedError
