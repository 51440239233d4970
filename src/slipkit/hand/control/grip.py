"""Grip control after touch: the paper's slip prevention and a minimal-force stabiliser.

* :class:`PaperGrip`: "the hand will tighten its grip on the object and will continue to
  tighten its grip until slipping is no longer detected": a fixed motor step per control
  period while the detector calls slip, never loosening.
* :class:`MinimalForceStabiliser`: tighten fast while slip is detected; once slip has been
  quiet for a while, relax step by step until slip returns or the floor is reached; a
  slip while relaxing raises the floor to that grip plus a margin (the paper's "just
  enough": the grip ends near the least force that holds, not at the overshoot that
  detection and motor delays cause).

Both act on motor position targets of the grasping fingers (the hand's only input) and
report whether they are in a grip change (``tightening``: the Tightened events) and whether
their last command changed the grip (``stepping``), which a detector is given to discount
pressure changes the controller causes itself (the recordings' tightening flag means the
same: a grip step in that period); :class:`~.hold.HoldController`
pairs one with a slip detector. :data:`GRIPS` names them (the one place).

* :class:`LoadGrip` / :class:`RigidityAwareGrip`: close to a motor load and hold it, a
  controller of its own (``step(obs) -> Action``). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.control import Action
from slipkit.hand.control.events import Tightened
from slipkit.hand.interface import (
    CONTROL_DT_S,
    GRASP_FINGERS,
    N_FINGERS,
    HandCommand,
    HandObservation,
)

__all__ = [
    "GRIPS",
    "GRIP_NAMES",
    "GripDiagnostics",
    "PaperGripConfig",
    "PaperGrip",
    "StabiliserConfig",
    "MinimalForceStabiliser",
    "make_grip",
    "LoadGripConfig",
    "LoadGrip",
    "RigidityAwareGrip",
]


@dataclass(frozen=True)
class PaperGripConfig:
    """The paper's tighten-while-slipping rule."""

    tighten_step_rad: float = param(
        0.02, unit="rad", gt=0.0, le=1.0, doc="Motor step per control period while slipping."
    )
    max_motor_rad: float = param(6.0, unit="rad", gt=0.0, le=10.0, doc="Motor position limit.")
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="The grasping fingers."
    )

    def __post_init__(self) -> None:
        validate(self)


class PaperGrip:
    name = "paper"

    def __init__(self, config: PaperGripConfig | None = None) -> None:
        self.config = config or PaperGripConfig()
        self.tightening = False
        self.targets = np.zeros(N_FINGERS)

    def reset(self, targets: np.ndarray) -> None:
        self.targets = np.asarray(targets, float).copy()
        self.tightening = False

    @property
    def stepping(self) -> bool:
        """Whether the last command changed the grip (the detector's efference copy)."""
        return self.tightening

    def update(
        self, slip: bool, dt_s: float, arm_moving: bool = False, motor_load_n=None
    ) -> np.ndarray:
        cfg = self.config
        self.tightening = bool(slip)
        if slip:
            for k in cfg.fingers:
                self.targets[k] = min(cfg.max_motor_rad, self.targets[k] + cfg.tighten_step_rad)
        return self.targets.copy()


@dataclass(frozen=True)
class StabiliserConfig:
    """The minimal-force stabiliser: tighten while slip is detected, then relax step by step
    until slip returns (the paper's "just enough")."""

    tighten_rate_rad_s: float = param(
        6.0, unit="rad/s", gt=0.0, le=50.0, doc="Motor rate while slip is detected."
    )
    settle_s: float = param(
        0.12, unit="s", ge=0.0, le=5.0, doc="Quiet time (no slip detected) before relaxing."
    )
    relax_rate_rad_s: float = param(
        0.5,
        unit="rad/s",
        ge=0.0,
        le=50.0,
        doc="Relaxing rate after a caught slip, down to the floor (0 = never relax: the "
        "paper's rule with a faster tightening).",
    )
    relax_gain_per_s: float = param(
        1.0,
        unit="1/s",
        ge=0.0,
        le=100.0,
        doc="Relaxing also gives back this share per second of the squeeze above the floor "
        "(far above it, e.g. after a long tightening, the grip comes down fast, near it "
        "slowly).",
    )
    relax_max_rad_s: float = param(
        2.0,
        unit="rad/s",
        gt=0.0,
        le=50.0,
        doc="The fastest relaxing (faster, the grip's own pressure drop reads as slip).",
    )
    margin_rad: float = param(
        0.05,
        unit="rad",
        ge=0.0,
        le=2.0,
        doc="When slip returns while relaxing, the floor becomes that grip plus this margin: "
        "the grip never relaxes below it again.",
    )
    floor_confirm_s: float = param(
        0.02,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="A slip while relaxing raises the floor once it has been called this long (a "
        "shorter call, e.g. the relaxing's own pressure drop read as slip, tightens a "
        "little and relaxing goes on to the old floor).",
    )
    reprobe: bool = param(
        True,
        doc="A new slip while holding (the load changed) lowers the floor to the touch grip "
        "again: the next relaxing finds the grip the new load needs (False: the floor only "
        "rises).",
    )
    saturated_load_n: float = param(
        145.0,
        unit="N",
        gt=0.0,
        le=1000.0,
        doc="A finger whose motor load reaches this (just below the motor's limit, 150 N "
        "here) is not tightened further.",
    )
    still_to_relax: bool = param(
        True,
        doc="Relax only while the arm is still (its own state): a slip under the arm's "
        "inertial loads says nothing about the grip the object needs at rest.",
    )
    min_tighten_s: float = param(
        0.008,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="Each call tightens for at least this long (0 = only while called; 0.008 = the "
        "call's period and the next): a slip call that flickers, its evidence dipping "
        "after each of the grip's own steps, still gets most of the tightening rate.",
    )
    min_tighten_in_motion: bool = param(
        False,
        doc="The least tightening per call only while the arm moves (with the arm still, "
        "where the grip relaxes to the least that holds, a call tightens only while called).",
    )
    motion_margin_rad: float = param(
        0.0,
        unit="rad",
        ge=0.0,
        le=2.0,
        doc="Feed-forward while the arm moves (its own state): the grip is raised by this "
        "much above the rule's target, as people raise their grip before they move an "
        "object (the arm's accelerations add to the load the rest grip was found for); "
        "given back once the arm is still. 0 = off.",
    )
    motion_margin_share: float = param(
        0.0,
        ge=0.0,
        le=5.0,
        doc="The feed-forward also adds this share of the rule's squeeze above the touch "
        "grip (a heavier object, found to need more squeeze, gets more margin).",
    )
    motion_ramp_rad_s: float = param(
        2.5,
        unit="rad/s",
        gt=0.0,
        le=50.0,
        doc="How fast the feed-forward margin is put on (it is given back at relax_rate_rad_s).",
    )
    relax_threshold_scale: float = param(
        0.6,
        gt=0.0,
        le=1.0,
        doc="While relaxing, a slip call needs only this share of the detector's (positive) "
        "threshold: a slip the relaxing starts is caught earlier, before it runs away "
        "(1 = the detector's own threshold). A call the relaxing's own pressure drop "
        "causes tightens a little; the floor rises only once a call is confirmed.",
    )
    relax_retreat: str = param(
        "call",
        choices=("off", "call", "confirmed"),
        doc="A slip called while relaxing tightens back to the grip the relaxing started "
        "from (the last grip that held), at the tightening rate, even once the call ends: "
        "on the call (call), once it has lasted floor_confirm_s (confirmed), or never (off).",
    )
    retreat_window_s: float = param(
        0.0,
        unit="s",
        ge=0.0,
        le=5.0,
        doc="How far a retreat goes back: to the grip this long before the call (the "
        "relaxing's own targets; a grip the object held at), or, if the relaxing is younger, "
        "to where it started (0 = always where the relaxing started: one late call undoes "
        "the whole relaxing).",
    )
    max_squeeze_rad: float = param(
        1.2,
        unit="rad",
        ge=0.0,
        le=10.0,
        doc="The rule tightens no further than this past the touch grip (0 = no cap but "
        "the motor's limit): the detectors' recordings squeeze at most 1 rad past touch, "
        "beyond it their calls on a still object climbed the grip to the motor's limit, "
        "and some objects are pushed out by a harder squeeze. See squeeze_lift_s.",
    )
    squeeze_lift_s: float = param(
        0.05,
        unit="s",
        ge=0.0,
        le=5.0,
        doc="A slip called this long without a break with a finger at the max_squeeze_rad "
        "cap lifts the cap by squeeze_lift_rad (a heavier object than the cap was set for); "
        "it comes back once the grip has relaxed below the first cap (0 = never lifted).",
    )
    squeeze_lift_rad: float = param(
        0.0,
        unit="rad",
        ge=0.0,
        le=10.0,
        doc="How far each lift of the squeeze cap raises it (see squeeze_lift_s; 0 = by "
        "max_squeeze_rad).",
    )
    cap_at_rest: bool = param(
        True,
        doc="Once the arm stops, a lifted squeeze cap comes back to max_squeeze_rad (the lift "
        "met the motion's loads): a grip above it comes down to it at come_down_rad_s, a "
        "call there pauses that (until quiet for settle_s; come_down_pause) but does not "
        "tighten, and neither "
        "a retreat nor a raised floor goes above the cap; a slip called at the cap with the "
        "arm still for squeeze_lift_s lifts it again (False, the earlier runs: the cap comes "
        "back only once the grip has relaxed below it).",
    )
    rest_lift_s: float = param(
        0.0,
        unit="s",
        ge=0.0,
        le=5.0,
        doc="cap_at_rest: with the arm still, a lift of the squeeze cap needs a call this "
        "long without a break (0 = squeeze_lift_s, as in arm motion).",
    )
    rest_squeeze_rad: float = param(
        0.0,
        unit="rad",
        ge=0.0,
        le=10.0,
        doc="cap_at_rest: the squeeze cap with the arm still (0 = max_squeeze_rad): a harder "
        "squeeze pushes some objects out of the hand, and at rest no inertial load asks "
        "for it.",
    )
    cap_probe_s: float = param(
        0.0,
        unit="s",
        ge=0.0,
        le=5.0,
        doc="cap_at_rest: slip called this long in all (with breaks) at the squeeze cap with "
        "the arm still, without lifting it, lowers the cap by cap_probe_rad: tightening "
        "there did not stop the calls, and a harder squeeze pushes some objects out; a "
        "sustained call at a lowered cap (the lift's) raises it back a step and ends the "
        "lowering until the arm moves again (0 = off).",
    )
    cap_probe_burst_s: float = param(
        0.0,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="cap_probe_s counts only calls shorter than this (a longer one starts the count "
        "afresh: a load that needs the grip calls on; 0 = every call counts).",
    )
    cap_probe_rad: float = param(
        0.2, unit="rad", gt=0.0, le=5.0, doc="cap_probe_s: each lowering of the cap."
    )
    cap_probe_min_rad: float = param(
        0.3, unit="rad", ge=0.0, le=5.0, doc="cap_probe_s: the lowest cap past the touch grip."
    )
    come_down_pause: bool = param(
        True,
        doc="cap_at_rest: a slip call pauses the coming down to the cap until quiet for "
        "settle_s (False: the grip comes down to the cap whatever is called).",
    )
    come_down_rad_s: float = param(
        2.0,
        unit="rad/s",
        gt=0.0,
        le=50.0,
        doc="cap_at_rest: how fast a grip above the cap relaxes to it once the arm is still.",
    )
    relax_mode: str = param(
        "ramp",
        choices=("ramp", "steps"),
        doc="How the grip relaxes: a continuous ramp (ramp), or steps with a listening "
        "pause after each (steps): the grip steps down by relax_step_share of its excess "
        "above the floor (at least relax_step_rad) at relax_max_rad_s, then holds still for "
        "relax_pause_s; a grip that held through its pause is the one a retreat goes back "
        "to, and the relaxing's lower bar (relax_threshold_scale) applies only in the "
        "pauses, relax_dead_s after the step ended (the step's own pressure drop is judged "
        "at the detector's own bar).",
    )
    relax_step_share: float = param(
        0.25,
        gt=0.0,
        le=1.0,
        doc="steps: each step gives back this share of the grip's excess above the floor.",
    )
    relax_step_rad: float = param(
        0.05, unit="rad", gt=0.0, le=2.0, doc="steps: the least step (motor travel)."
    )
    relax_pause_s: float = param(
        0.06, unit="s", ge=0.0, le=2.0, doc="steps: the listening pause after each step."
    )
    relax_dead_s: float = param(
        0.02,
        unit="s",
        ge=0.0,
        le=2.0,
        doc="steps: the start of each pause where the relaxing's lower bar does not apply "
        "yet (the step's own pressure drop settling).",
    )
    max_motor_rad: float = param(6.0, unit="rad", gt=0.0, le=10.0, doc="Motor position limit.")
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="The grasping fingers."
    )

    def __post_init__(self) -> None:
        validate(self)


class MinimalForceStabiliser:
    """Tighten at ``tighten_rate_rad_s`` while slip is detected; after ``settle_s`` without
    slip (and, with ``still_to_relax``, with the arm still), relax (``relax_rate_rad_s`` plus
    ``relax_gain_per_s`` of the excess, at most ``relax_max_rad_s``) down to the floor, at
    first the touch grip. If slip returns while relaxing and lasts ``floor_confirm_s``, the
    grip there was not enough: the floor rises to it plus ``margin_rad``, the grip
    tightens again and later relaxes to the new floor. A new slip while holding (the load
    changed) lowers the floor to the touch grip again (``reprobe``). A slip called while
    relaxing also sends the grip back to where that relaxing started (``relax_retreat``), and
    while relaxing a call needs only ``relax_threshold_scale`` of the detector's threshold
    (:meth:`call_threshold`, applied by the hold controller). The rule tightens no further
    than ``max_squeeze_rad`` past the touch grip unless a slip is called on at that cap for
    ``squeeze_lift_s`` (:meth:`_lift_cap`); with ``cap_at_rest`` such a lift ends when the arm
    stops and the grip comes down to the cap (:meth:`_come_down`). The grip ends near the
    least that holds the object against the current load."""

    name = "minforce"

    def __init__(self, config: StabiliserConfig | None = None) -> None:
        self.config = config or StabiliserConfig()
        self.targets = np.zeros(N_FINGERS)
        self.floor = np.zeros(N_FINGERS)
        self.tightening = False
        self.reset(self.targets)

    def reset(self, targets: np.ndarray) -> None:
        self.targets = np.asarray(targets, float).copy()
        self.floor = self.targets.copy()
        self._touch = self.targets.copy()
        self.tightening = False
        self._state = "hold"
        self._quiet_s = 0.0
        self._probe: np.ndarray | None = None  # the grip where slip returned while relaxing
        self._probe_s = 0.0
        self._ff = 0.0  # the feed-forward margin on now, rad
        self._burst_s = 0.0  # what is left of the last call's least tightening, s
        self._held = self.targets.copy()  # the grip a relaxing started from (it held)
        self._retreat: np.ndarray | None = None  # the grip a retreat climbs back to
        self._relaxed: list[np.ndarray] = []  # this relaxing's targets, one per period
        self._last_out = self.targets.copy()
        self._lift = 0.0  # how far the max_squeeze_rad cap has been lifted, rad
        self._moved = False  # whether the arm moved in the last period (cap_at_rest)
        self._drop = 0.0  # how far the cap is lowered at rest now (cap_probe_s), rad
        self._drop_locked = False  # a lowered cap was raised back: no more lowering
        self._cap_calls_s = 0.0  # slip called at the cap at rest since the last lowering, s
        self._burst_now_s = 0.0  # how long the call now has lasted at the cap, s
        self._at_cap_s = 0.0  # how long slip has been called at the cap, s
        self._step_goal: np.ndarray | None = None  # steps: the grip this step goes down to
        self._pause_s = 0.0  # steps: how long this listening pause has lasted, s
        self.stepping = False

    @property
    def relaxing(self) -> bool:
        """Whether the rule is relaxing the grip now (the arm still)."""
        return self._state == "relax"

    @property
    def listening(self) -> bool:
        """Whether a slip call needs only the relaxing's lower bar now: while relaxing
        (ramp), or in a listening pause past ``relax_dead_s`` (steps)."""
        if not self.relaxing:
            return False
        if self.config.relax_mode == "ramp":
            return True
        return self._step_goal is None and self._pause_s >= self.config.relax_dead_s - 1e-12

    def call_threshold(self, threshold: float) -> float:
        """The threshold a slip call needs now: lowered while :attr:`listening`
        (``relax_threshold_scale``)."""
        if self.listening and threshold > 0.0:
            return threshold * self.config.relax_threshold_scale
        return threshold

    def update(
        self, slip: bool, dt_s: float, arm_moving: bool = False, motor_load_n=None
    ) -> np.ndarray:
        """One control period: ``slip`` the detector's call, ``arm_moving`` the arm's own
        state (with ``still_to_relax``, relaxing waits while the arm moves), the motor
        loads (a finger at its motor's load limit is not tightened further: its target
        would only run ahead, travel the relaxing must later give back for nothing)."""
        cfg = self.config
        f = list(cfg.fingers)
        wait = cfg.still_to_relax and arm_moving
        if cfg.cap_at_rest and self._moved and not arm_moving:
            self._lift, self._at_cap_s = 0.0, 0.0  # the arm stopped: back to the first cap
        self._moved = bool(arm_moving)
        self._probe_cap(slip, dt_s)
        if not slip:
            self._at_cap_s = 0.0  # a break in the call
        if cfg.cap_at_rest and not arm_moving and np.any(self.targets[f] > self._ceiling() + 1e-9):
            self._come_down(slip, dt_s)
        elif slip:
            if self._state == "relax" and not wait:  # relaxed too far? (once it lasts)
                self._probe, self._probe_s = self.targets[f].copy(), 0.0
                if cfg.relax_retreat == "call":
                    self._retreat = self._retreat_target(dt_s)
            elif self._state == "hold" and cfg.reprobe:  # the load changed: probe afresh
                self.floor[f] = self._touch[f]
            if self._probe is not None:
                self._probe_s += dt_s
                if self._probe_s >= cfg.floor_confirm_s - 1e-12:  # this grip does not hold
                    self.floor[f] = np.minimum(
                        self._ceiling(),
                        np.maximum(self.floor[f], self._probe + cfg.margin_rad),
                    )
                    self._probe = None
                    if cfg.relax_retreat == "confirmed":
                        self._retreat = self._retreat_target(dt_s)
            self._state = "tighten"
            self._step_up(dt_s, motor_load_n)
            self._lift_cap(dt_s, arm_moving)
            burst = cfg.min_tighten_s if (arm_moving or not cfg.min_tighten_in_motion) else 0.0
            self._burst_s = burst - dt_s
        elif self._burst_s > 1e-12:  # a call's tightening goes on for min_tighten_s
            self._burst_s -= dt_s
            self._step_up(dt_s, motor_load_n)
        elif self._retreat is not None:  # back up to the grip that held, no further
            before = self.targets[f].copy()
            self._step_up(dt_s, motor_load_n)
            self.targets[f] = np.maximum(before, np.minimum(self.targets[f], self._retreat))
            if np.all((self.targets[f] >= self._retreat - 1e-12) | (self.targets[f] == before)):
                self._retreat = None  # back where it held (or at the load limit)
        elif self._state == "tighten":
            self._probe = None
            self._quiet_s += dt_s
            if self._quiet_s >= cfg.settle_s:
                self._state = "relax" if cfg.relax_rate_rad_s > 0.0 else "hold"
                self._held = self.targets.copy()
                self._relaxed = []
                self._step_goal, self._pause_s = None, cfg.relax_pause_s  # step at once
        elif self._state == "relax" and not wait and cfg.relax_mode == "steps":
            self._relax_steps(dt_s)
        elif self._state == "relax" and not wait:
            excess = np.maximum(0.0, self.targets[f] - self.floor[f])
            rate = np.minimum(
                cfg.relax_max_rad_s, cfg.relax_rate_rad_s + cfg.relax_gain_per_s * excess
            )
            step = rate * dt_s
            self.targets[f] = np.maximum(self.floor[f], self.targets[f] - step)
            if cfg.retreat_window_s > 0.0:  # this relaxing's grips, the last window of them
                self._relaxed.append(self.targets[f].copy())
                del self._relaxed[: -(int(round(cfg.retreat_window_s / dt_s)) + 1)]
            if np.all(self.targets[f] <= self.floor[f] + 1e-12):
                self._state = "hold"
            self._lower_cap()
        ff_changed = self._feed_forward(slip, dt_s, arm_moving)
        self.tightening = self._state in ("tighten", "relax") or ff_changed
        out = self.targets.copy()
        out[f] = np.minimum(cfg.max_motor_rad, out[f] + self._ff)
        self.stepping = bool(np.any(np.abs(out[f] - self._last_out[f]) > 1e-12))
        self._last_out = out.copy()
        return out

    def _relax_steps(self, dt_s: float) -> None:
        """One period of the stepped relaxing: go down to the step's goal at
        ``relax_max_rad_s``, then listen for ``relax_pause_s``; a grip that held through its
        pause is where a retreat goes back to (``_held``), and the next step starts."""
        cfg = self.config
        f = list(cfg.fingers)
        if self._step_goal is None:
            self._pause_s += dt_s
            if self._pause_s < cfg.relax_pause_s - 1e-12:
                return
            self._held = self.targets.copy()  # it held through the pause
            if np.all(self.targets[f] <= self.floor[f] + 1e-12):
                self._state = "hold"
                return
            excess = np.maximum(0.0, self.targets[f] - self.floor[f])
            step = np.maximum(cfg.relax_step_rad, cfg.relax_step_share * excess)
            self._step_goal = np.maximum(self.floor[f], self.targets[f] - step)
        self.targets[f] = np.maximum(self._step_goal, self.targets[f] - cfg.relax_max_rad_s * dt_s)
        if np.all(self.targets[f] <= self._step_goal + 1e-12):
            self._step_goal, self._pause_s = None, 0.0
        self._lower_cap()

    def _lower_cap(self) -> None:
        """A lifted squeeze cap comes back once the grip has relaxed below the first cap."""
        f = list(self.config.fingers)
        if self._lift > 0.0 and np.all(self.targets[f] < self._touch[f] + self._squeeze() - 1e-12):
            self._lift = 0.0

    def _come_down(self, slip: bool, dt_s: float) -> None:
        """``cap_at_rest``: above the squeeze cap with the arm still, the grip relaxes to the
        cap at ``come_down_rad_s``. A call there (beyond the squeeze the detector's
        recordings know) does not tighten it and sends it back nowhere: it pauses the coming
        down until the call has been quiet for ``settle_s``; a call that lasts
        ``squeeze_lift_s`` lifts the cap again, and the rule is back to its own course."""
        cfg = self.config
        f = list(cfg.fingers)
        if slip:
            self._lift_cap(dt_s, False)
            self._quiet_s = 0.0
        else:
            self._quiet_s += dt_s
        top = self._ceiling()
        if not cfg.come_down_pause or self._quiet_s >= cfg.settle_s - 1e-12:
            step = cfg.come_down_rad_s * dt_s
            self.targets[f] = np.minimum(self.targets[f], np.maximum(top, self.targets[f] - step))
        self.floor[f] = np.minimum(self.floor[f], top)
        self._state, self._burst_s = "tighten", 0.0
        self._probe = self._retreat = None

    def _ceiling(self) -> np.ndarray:
        """The highest floor (and, with ``cap_at_rest``, retreat): the squeeze cap as lifted
        now, or the motor's limit."""
        cfg = self.config
        f = list(cfg.fingers)
        top = np.full(len(f), cfg.max_motor_rad)
        if cfg.cap_at_rest and cfg.max_squeeze_rad > 0.0:
            top = np.minimum(top, self._touch[f] + self._squeeze() + self._lift)
        return top

    def _probe_cap(self, slip: bool, dt_s: float) -> None:
        """``cap_probe_s``: calls at the cap with the arm still that neither stop nor lift
        it lower the cap a step (see the parameter)."""
        cfg = self.config
        if self._moved or not cfg.cap_at_rest or cfg.cap_probe_s <= 0.0:
            self._drop, self._drop_locked, self._cap_calls_s = 0.0, False, 0.0
            return
        f = list(cfg.fingers)
        at_cap = np.any(self.targets[f] >= self._ceiling() - 1e-9)
        if self._drop_locked or not at_cap:
            self._burst_now_s = 0.0
            return
        if slip:
            self._burst_now_s += dt_s
            if cfg.cap_probe_burst_s > 0.0:
                if self._burst_now_s >= cfg.cap_probe_burst_s - 1e-12:
                    self._cap_calls_s = 0.0  # a long call: a load that needs the grip
                return
            self._cap_calls_s += dt_s
        else:
            if cfg.cap_probe_burst_s > 0.0 and 0.0 < self._burst_now_s < cfg.cap_probe_burst_s:
                self._cap_calls_s += self._burst_now_s  # a short call ended: count it
            self._burst_now_s = 0.0
        if self._cap_calls_s >= cfg.cap_probe_s - 1e-12:
            base = cfg.rest_squeeze_rad or cfg.max_squeeze_rad
            self._drop = min(self._drop + cfg.cap_probe_rad, max(0.0, base - cfg.cap_probe_min_rad))
            self._cap_calls_s = 0.0

    def _squeeze(self) -> float:
        """The squeeze cap now, before any lift: ``rest_squeeze_rad`` with the arm still
        (``cap_at_rest``), else ``max_squeeze_rad``."""
        cfg = self.config
        if cfg.cap_at_rest and not self._moved:
            return (cfg.rest_squeeze_rad or cfg.max_squeeze_rad) - self._drop
        return cfg.max_squeeze_rad

    def _retreat_target(self, dt_s: float) -> np.ndarray:
        """The grip a retreat climbs back to: ``retreat_window_s`` before the call, or where
        this relaxing started (``_held``) if it is younger or the window is 0."""
        cfg = self.config
        n = int(round(cfg.retreat_window_s / dt_s))
        if cfg.retreat_window_s > 0.0 and len(self._relaxed) > n:
            goal = self._relaxed[-(n + 1)].copy()
        else:
            goal = self._held[list(cfg.fingers)].copy()
        return np.minimum(goal, self._ceiling())

    def _lift_cap(self, dt_s: float, arm_moving: bool) -> None:
        """A slip called at the squeeze cap without a break for ``squeeze_lift_s`` lifts it
        (with ``cap_at_rest`` and the arm still: for ``rest_lift_s``, if set)."""
        cfg = self.config
        if cfg.max_squeeze_rad <= 0.0 or cfg.squeeze_lift_s <= 0.0:
            return
        need = cfg.squeeze_lift_s
        if cfg.cap_at_rest and not arm_moving and cfg.rest_lift_s > 0.0:
            need = cfg.rest_lift_s
        f = list(cfg.fingers)
        cap = self._touch[f] + self._squeeze() + self._lift
        if np.any(self.targets[f] >= cap - 1e-9):
            self._at_cap_s += dt_s
            if self._at_cap_s >= need - 1e-12:
                if self._drop > 0.0:  # a lowered cap: back up a step, no more lowering
                    self._drop = max(0.0, self._drop - cfg.cap_probe_rad)
                    self._drop_locked = True
                else:
                    self._lift += cfg.squeeze_lift_rad or cfg.max_squeeze_rad
                self._at_cap_s = 0.0
        else:
            self._at_cap_s = 0.0

    def _step_up(self, dt_s: float, motor_load_n) -> None:
        """One period of tightening, except on fingers at their motor's load limit (or at
        ``max_squeeze_rad`` past the touch grip)."""
        cfg = self.config
        f = list(cfg.fingers)
        step = np.full(len(f), cfg.tighten_rate_rad_s * dt_s)
        if motor_load_n is not None:
            load = np.nan_to_num(np.asarray(motor_load_n, float)[f], nan=0.0)
            step[load >= cfg.saturated_load_n] = 0.0
        top = np.full(len(f), cfg.max_motor_rad)
        if cfg.max_squeeze_rad > 0.0:
            top = np.minimum(top, self._touch[f] + self._squeeze() + self._lift)
        self.targets[f] = np.maximum(self.targets[f], np.minimum(top, self.targets[f] + step))
        self._quiet_s = 0.0

    def _feed_forward(self, slip: bool, dt_s: float, arm_moving: bool) -> bool:
        """Put the motion margin on while the arm moves, give it back once it is still; a
        slip with the arm still folds what is left of it into the rule's target (the grip
        does not drop under a slip). True while the margin changes."""
        cfg = self.config
        f = list(cfg.fingers)
        if cfg.motion_margin_rad <= 0.0 and cfg.motion_margin_share <= 0.0 and self._ff == 0.0:
            return False
        before = self._ff
        if slip and not arm_moving and self._ff > 0.0:
            self.targets[f] = np.minimum(cfg.max_motor_rad, self.targets[f] + self._ff)
            self._ff = 0.0
            return True
        if arm_moving:
            squeeze = float(np.max(self.targets[f] - self._touch[f]))
            goal = cfg.motion_margin_rad + cfg.motion_margin_share * max(0.0, squeeze)
            if goal > self._ff:
                self._ff = min(goal, self._ff + cfg.motion_ramp_rad_s * dt_s)
        elif self._ff > 0.0:
            self._ff = max(0.0, self._ff - cfg.relax_rate_rad_s * dt_s)
        return self._ff != before


#: The grip rules after touch, by name (the one place their names live).
GRIPS: dict[str, type] = {c.name: c for c in (PaperGrip, MinimalForceStabiliser)}
GRIP_NAMES: tuple[str, ...] = tuple(GRIPS)


def make_grip(name: str, config=None):
    """A grip rule by name (one of :data:`GRIP_NAMES`)."""
    if name not in GRIPS:
        raise ConfigError(
            f"grip controller {name!r} is not known; allowed: {', '.join(GRIP_NAMES)}"
        )
    return GRIPS[name](config)


@dataclass(frozen=True)
class LoadGripConfig:
    """Grip at a motor load (tendon tension) with a position-servoed tendon hand: close
    until the load reaches the target, then hold the motor there; close again if the load
    falls below ``rearm_fraction`` of the target (the object settled or crept)."""

    close_rate_rad_s: float = param(
        0.5, unit="rad/s", gt=0.0, le=50.0, doc="Motor rate while closing to the load."
    )
    rearm_fraction: float = param(
        0.0,
        ge=0.0,
        lt=1.0,
        doc="Close again below this share of the target load (0 = never: the grip is set "
        "once; re-closing on every load dip walks a soft object out of the fingers' V).",
    )
    max_motor_rad: float = param(6.0, unit="rad", gt=0.0, le=10.0, doc="Motor position limit.")
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="The grasping fingers."
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class GripDiagnostics:
    """A load grip's state: its target load, whether it is still closing, its targets."""

    target_load_n: float
    tightening: bool
    targets_rad: tuple[float, ...]


class LoadGrip:
    """Per grasping finger: close until ``target_load_n``, hold, re-close on a load drop.
    No integrator: a soft object's slow load response cannot wind it up. :meth:`step`
    reads the observation's motor loads; the action carries :class:`~.events.Tightened`
    while a finger is closing."""

    name = "load"

    def __init__(
        self,
        target_load_n: float,
        config: LoadGripConfig | None = None,
        dt_s: float = CONTROL_DT_S,
    ) -> None:
        if not (np.isfinite(target_load_n) and 0.0 < target_load_n <= 1000.0):
            raise ConfigError(f"target_load_n = {target_load_n!r} is out of range: (0, 1000] N")
        self.config = config or LoadGripConfig()
        self.target_load_n = float(target_load_n)
        self.dt_s = dt_s
        self._targets = np.zeros(N_FINGERS)
        self._tightening = False
        self._closing = {k: True for k in self.config.fingers}

    def reset(self, targets) -> None:
        """Start from motor targets ``targets`` (e.g. the touch grip)."""
        self._targets = np.asarray(targets, float).copy()
        self._closing = {k: True for k in self.config.fingers}

    def step(self, obs: HandObservation) -> Action[HandCommand]:
        cfg = self.config
        for k in cfg.fingers:
            load = float(obs.motor_load_n[k])
            if self._closing[k] and load >= self.target_load_n:
                self._closing[k] = False
            elif not self._closing[k] and load < cfg.rearm_fraction * self.target_load_n:
                self._closing[k] = True
            if self._closing[k]:
                self._targets[k] = min(
                    cfg.max_motor_rad, self._targets[k] + cfg.close_rate_rad_s * self.dt_s
                )
        self._tightening = any(self._closing.values())
        events = (Tightened(obs.time_s),) if self._tightening else ()
        return Action(HandCommand(motor_position_rad=tuple(self._targets)), events)

    def diagnostics(self) -> GripDiagnostics:
        return GripDiagnostics(
            self.target_load_n, self._tightening, tuple(float(x) for x in self._targets)
        )


class RigidityAwareGrip(LoadGrip):
    """The paper's future work: the grip force follows the object's class. A deformable
    object is held at ``deformable_load_n`` (less squeeze, less deformation), a rigid one at
    ``rigid_load_n``."""

    name = "class-aware"

    def __init__(
        self,
        deformable: bool,
        rigid_load_n: float,
        deformable_load_n: float,
        config: LoadGripConfig | None = None,
        dt_s: float = CONTROL_DT_S,
    ) -> None:
        super().__init__(deformable_load_n if deformable else rigid_load_n, config, dt_s)
        self.deformable = bool(deformable)
