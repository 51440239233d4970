"""The pivot protocol every paper-000 controller runs, its events and its diagnostics.

Hold, open the gripper until the object slips under gravity, and re-close at the moment
the controller's rule (:meth:`PivotController.should_close`) says the object will come to
rest at the target. The opening is found by touch (:meth:`PivotController.reset` without
an ``open_position``): from the firm hold the grip offset beyond the contact position
decays exponentially (a constant relative loosening rate, so the overshoot past the
slipping grip is a fixed fraction of it, whatever the object) until the touch estimate
has turned ``search_turn_deg`` from its value at the hold; the grip then steps back
tighter by what it loosened during ``search_backoff_s`` (the loop and detection delay),
and the slip goes on near the least slipping grip. If touch sees too little turn later,
the protocol opens one count more (the start assist). Nothing about the object is known:
only touch and the finger encoder. A recording protocol (the demonstrations) may instead
set the opening (``open_position``). :meth:`PivotController.step` returns a :class:`~slipkit.core.control.Action`
whose command is the gripper closing value (or None: unchanged) and whose events say
what happened: :class:`Opened`, :class:`Loosened`, :class:`Reclosed`,
:class:`CorrectionStarted`, :class:`ToolTurned`, :class:`~slipkit.core.control.Done`, and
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
from slipkit.core.control import Action, Done, Event, Fault
from slipkit.pivot.control.arm_motion import ArmMotion, ArmMotionConfig
from slipkit.pivot.control.drop_guard import DropGuard, DropGuardConfig, footprint_radius_mm
from slipkit.pivot.control.estimation import (
    StripeTemplateMatcher,
    TactileAngleTracker,
    TrackingFilter,
)
from slipkit.pivot.control.health import TaxelHealth, TaxelHealthConfig
from slipkit.pivot.interface import CLOSING_MAX, CONTROL_DT_S

__all__ = [
    "PivotProtocol",
    "Opened",
    "Loosened",
    "SlipDetected",
    "DropRisk",
    "Reclosed",
    "CorrectionStarted",
    "ToolTurned",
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
class SlipDetected(Event):
    """The opening search saw the slip start: the grip steps back to ``position``."""

    position: int
    turned_deg: float


@dataclass(frozen=True)
class DropRisk(Event):
    """The drop guard saw translational slip: the protocol re-closes at once."""

    reason: str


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
class ToolTurned(Event):
    """The wrist recovery: with the grip closed, the end-effector turns about the grasp axis
    towards ``ee_angle_deg`` (this frame's set point of the turn), and the held object with
    it, in the frame of the target (the angle to the floor)."""

    ee_angle_deg: float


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
    extra_counts: int  # counts loosened after the slip started (stalls)
    response_delay_s: float
    corrections: int = 0
    rest_estimates_deg: tuple[float, ...] = ()
    correction_log: tuple[CorrectionRecord, ...] = ()
    #: wrist recoveries started, and the end-effector turn they asked for in total (deg)
    wrist_turns: int = 0
    wrist_turn_deg: float = 0.0
    #: the drop guard's first reason to re-close ("" = it never fired)
    drop_risk: str = ""


@dataclass(frozen=True)
class PivotProtocol:
    """What every pivot controller does around its re-close rule."""

    hold_s: float = param(0.2, unit="s", ge=0.0, le=10.0, doc="Firm hold before the opening.")
    hold_counts: float = param(
        37.5,
        ge=1.0,
        le=255.0,
        doc="The firm hold's closing value beyond the fingers' position (counts; the "
        "gripper's hold force over its servo stiffness): where the opening starts.",
    )
    loosen_time_constant_s: float = param(
        0.25,
        unit="s",
        gt=0.0,
        le=10.0,
        doc="While touch sees no turn, the grip offset beyond the fingers decays as "
        "exp(-t / this): the opening search from the hold, and again whenever the slip stalls.",
    )
    turn_window_s: float = param(
        0.25,
        unit="s",
        gt=0.0,
        le=5.0,
        doc="The slip is going on while the touch estimate turned at least turn_min_deg "
        "over this window (from the hold, at the start).",
    )
    turn_min_deg: float = param(
        1.5, unit="deg", gt=0.0, le=20.0, doc="Turn over turn_window_s that counts as slipping."
    )
    backoff_s: float = param(
        0.05,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="When touch sees the turn (re)start, the grip steps back by what it loosened "
        "over this long (the loop and detection delay): the slip goes on near the least "
        "slipping grip.",
    )
    min_offset_counts: float = param(
        1.0,
        ge=0.0,
        le=255.0,
        doc="The loosening never commands less than this beyond the fingers' measured "
        "position (counts): the servo's error is the grip force, so this is the least grip.",
    )
    gravity_scale_max: float = param(
        3.0,
        ge=1.0,
        le=20.0,
        doc="Once the slip goes on, the grip offset grows with the gravity torque, "
        "sin(estimate) / sin(estimate at the slip's start), up to this factor (1: off): "
        "the friction torque is proportional to the grip force, gravity's to the sine, so "
        "the slip does not race as the object turns towards horizontal.",
    )
    slide_margin: float = param(
        1.5,
        ge=1.0,
        le=10.0,
        doc="After a drop-risk re-close, later slips of the trial (corrections) never "
        "loosen below this times the grip offset the slide was caught at.",
    )
    search_max_s: float = param(
        3.0,
        unit="s",
        gt=0.0,
        le=30.0,
        doc="No turn this long after the opening: the search gives up and re-closes with a fault.",
    )
    max_slip_s: float = param(
        6.0, unit="s", gt=0.1, le=30.0, doc="Re-close anyway this long after the slip started."
    )
    close_position: int = param(
        CLOSING_MAX,
        ge=0,
        le=CLOSING_MAX,
        doc="Closing value of the re-close (255: as hard as possible).",
    )
    touch_tracking: TrackingFilter = param(
        TrackingFilter(),
        doc="The temporal filter of the touch estimate (the template match's per-angle "
        "similarities with a prior from the last estimate and its speed).",
    )
    drop_guard: DropGuardConfig = param(
        DropGuardConfig(), doc="Re-close when touch sees translational slip."
    )
    arm_motion: ArmMotionConfig = param(  # hook: slipkit.pivot.control.arm_motion
        ArmMotionConfig(), doc="No loosening while the arm's own TCP accelerates."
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
        self.drop_guard = DropGuard(self.protocol.drop_guard)
        self.arm_motion = ArmMotion(self.protocol.arm_motion)  # hook: arm_motion

    def reset(
        self, target_deg: float, initial_deg: float, open_position: int | None = None
    ) -> None:
        """Start a trial: target angle, the known start angle, and the slight opening's g
        if a recording protocol sets it (None: the opening is found by touch)."""
        self.target_deg = float(target_deg)
        self.tracker = TactileAngleTracker(
            initial_deg, estimator=_matcher(), tracking=self.protocol.touch_tracking
        )
        self.preset_opening = open_position is not None
        self.open_position = int(open_position) if open_position is not None else -1
        self.phase = "hold"
        self.t_open = math.nan
        self.t_slip = math.nan
        self._contact = math.nan
        self._finger = math.nan
        self._offset = math.nan
        self.slip_offset = math.nan
        self.slide_offset = 0.0  # least grip offset for later slips, after a drop risk
        self._slip_sin = math.nan
        self._command = -1
        self._turning = False
        self._hold_deg = float(initial_deg)
        self._recent: list[tuple[float, float]] = []
        self.t_close = math.nan
        self.angle_at_close = math.nan
        self.extra_counts = 0
        self.estimate_deg = initial_deg
        self._hold_pressure = math.nan
        self.response_delay_s = math.nan
        self.last_prediction: np.ndarray | None = None
        self.health.reset()
        self.drop_guard.reset()
        self.arm_motion.reset()  # hook: arm_motion
        self.drop_reason = ""
        self.taxels = np.zeros(0)
        self.dynamic = np.zeros(2)

    def sense(self, obs) -> np.ndarray:
        """Read touch from one frame: invalid taxels masked and repaired from the other pad
        (:class:`~.health.TaxelHealth`), non-finite dynamic values as 0, the touch estimate
        updated; returns the repaired taxel image (also :attr:`taxels`)."""
        self.taxels = self.health.repaired(obs.taxels_kpa)
        dyn = np.asarray(obs.dynamic, dtype=float)
        self.dynamic = np.where(np.isfinite(dyn), dyn, 0.0)
        finger = float(obs.grip_closing)
        if math.isfinite(finger):
            self._finger = finger
        self.estimate_deg = self.tracker.update(self.taxels, obs.ee_angle_deg)
        self.arm_motion.update(obs)  # hook: arm_motion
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
            drop_risk=self.drop_reason,
        )

    def _reclosed(self, t: float) -> Reclosed:
        v = self.last_prediction
        pred = None if v is None else tuple(np.asarray(v).tolist())
        return Reclosed(t, self.protocol.close_position, self.estimate_deg, pred)

    def _measure_delay(self, t: float, pressure: float) -> None:
        # the loop's own latency, measured online: from the opening command to the first
        # frame whose total pressure shows the grip loosening
        if self.phase != "slip" or not math.isnan(self.response_delay_s):
            return
        # hook: arm_motion (from where the loosening resumed once the arm was steady)
        t0, p0 = self.arm_motion.delay_reference(t, pressure, self.t_open, self._hold_pressure)
        if pressure < 0.9 * p0:
            self.response_delay_s = t - t0

    def step(self, obs) -> Action[int]:
        """One 100 Hz observation in, a gripper closing value (or None) and events out."""
        pressure = float(np.sum(self.sense(obs)))
        p = self.protocol
        t = obs.time_s
        self._measure_delay(t, pressure)
        self._recent = [(tt, a) for tt, a in self._recent if tt >= t - p.turn_window_s - 1e-9]
        self._recent.append((t, self.estimate_deg))
        if self.phase == "hold":
            self._hold_pressure = pressure
            self._contact = float(obs.grip_closing)  # the fingers' position at the hold
            if t < p.hold_s:
                return Action()
            self.phase, self.t_open = "slip", t
            if self.preset_opening:
                self.t_slip = t
                self.slip_offset = self.open_position - self._contact
                return Action(self.open_position, (Opened(t, self.open_position),))
            self._hold_deg = float(np.median([a for _, a in self._recent]))
            self._offset = p.hold_counts
            self._command = self.open_position = self._loosened_position()
            return Action(self._command, (Opened(t, self._command),))
        if self.phase != "slip":
            return Action()
        closing = self._close_if_due(obs, t)
        if closing is not None or self.preset_opening:
            return closing or Action()
        return self._keep_slipping(t)

    def _close_if_due(self, obs, t: float) -> Action[int] | None:
        """The re-close, once the slip has started and the controller's rule says so."""
        p = self.protocol
        # the guard watches the search too (an object may slide before it turns), from
        # one turn window after the opening on
        searching = not math.isfinite(self.t_slip)
        risk = self.drop_risk() if not searching or t - self.t_open > p.turn_window_s else ""
        if searching and not risk:
            if t - self.t_open < p.search_max_s:
                return None
            self.phase, self.t_close, self.angle_at_close = "closed", t, self.estimate_deg
            reason = f"touch saw no turn in the {p.search_max_s:g} s after the opening"
            return Action(p.close_position, (self._reclosed(t), Fault(t, reason), Done(t)))
        if risk:
            self.note_slide()
            self.phase, self.t_close, self.angle_at_close = "closed", t, self.estimate_deg
            return Action(p.close_position, (DropRisk(t, risk), self._reclosed(t), Done(t)))
        if self.should_close(obs, t - self.t_slip) or t - self.t_slip >= p.max_slip_s:
            self.phase, self.t_close, self.angle_at_close = "closed", t, self.estimate_deg
            return Action(p.close_position, (self._reclosed(t), Done(t)))
        return None

    def touch_speed_deg_s(self) -> float:
        """The touch estimate's speed over the last turn window (medians of three frames
        at both ends)."""
        r = self._recent
        if len(r) < 4 or r[-1][0] - r[0][0] <= 0.0:
            return 0.0
        a1 = float(np.median([a for _, a in r[-3:]]))
        a0 = float(np.median([a for _, a in r[:3]]))
        return (a1 - a0) / (r[-2][0] - r[1][0])

    def drop_risk(self) -> str:
        """The drop guard's verdict on this frame ("" = none); remembered for the record."""
        t = self._recent[-1][0] if self._recent else math.nan
        risk = self.drop_guard.update(
            float(np.mean(self.dynamic)),
            self.touch_speed_deg_s(),
            footprint_radius_mm(self.taxels),
            t,
            float(np.sum(self.taxels)),
        )
        if risk and not self.drop_reason:
            self.drop_reason = risk
        return risk

    def note_slide(self) -> None:
        """The drop guard caught a slide at the current grip: later slips stay tighter."""
        if math.isfinite(self._offset):
            floor = self._offset * self.gravity_scale() * self.protocol.slide_margin
            self.slide_offset = max(self.slide_offset, floor)

    def _turned_deg(self) -> float:
        """Turn of the touch estimate over the last turn window (from the hold's median
        before the slip started): medians of five frames at both ends, against outliers."""
        now = float(np.median([a for _, a in self._recent[-5:]]))
        if not math.isfinite(self.t_slip):
            return now - self._hold_deg
        return now - float(np.median([a for _, a in self._recent[:5]]))

    def _loosened_position(self, scale: float = 1.0) -> int:
        """The command ``offset * scale`` counts beyond the fingers' measured position (the
        servo's error, i.e. the grip force), never less than ``min_offset_counts``."""
        base = self._finger if math.isfinite(self._finger) else self._contact
        least = math.ceil(base + self.protocol.min_offset_counts - 1e-9)
        offset = self._offset * scale
        return int(np.clip(max(round(base + offset), least), 0, CLOSING_MAX))

    def gravity_scale(self) -> float:
        """How much the gravity torque grew since the slip started (1 before it started),
        clipped to ``gravity_scale_max``."""
        if not math.isfinite(self._slip_sin):
            return 1.0
        now = max(math.sin(math.radians(self.estimate_deg)), 0.05)
        return float(np.clip(now / self._slip_sin, 1.0, self.protocol.gravity_scale_max))

    def _keep_slipping(self, t: float) -> Action[int]:
        """While touch sees no turn, loosen (the offset decays exponentially); when the
        turn (re)starts, step back by what the loosening did over ``backoff_s``."""
        p = self.protocol
        turning = self._turned_deg() >= p.turn_min_deg
        events: tuple[Event, ...] = ()
        if turning and not self._turning:
            self._offset *= math.exp(p.backoff_s / p.loosen_time_constant_s)
            if not math.isfinite(self.t_slip):
                self.t_slip = t
                self._slip_sin = max(math.sin(math.radians(self.estimate_deg)), 0.05)
                events = (SlipDetected(t, self._loosened_position(), self._turned_deg()),)
        elif not turning and t - self.t_slip < p.turn_window_s:
            turning = True  # a fresh slip: give touch one window to see it going on
        # hook: arm_motion (no loosening while the arm accelerates)
        elif not turning and self.arm_motion.steady(t):
            self._offset *= math.exp(-CONTROL_DT_S / p.loosen_time_constant_s)
        self._turning = turning
        if math.isfinite(self.t_slip):
            self.slip_offset = self._offset  # the grip the slip goes on at (counts)
        command = self._loosened_position(self.gravity_scale())
        if command == self._command and not events:
            return Action()
        if command < self._command and math.isfinite(self.t_slip):
            self.extra_counts += self._command - command
        self._command = self.open_position = command
        return Action(command, events)

    def should_close(self, obs, t_since_open: float) -> bool:
        raise NotImplementedError
