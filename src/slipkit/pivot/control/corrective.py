"""The corrective (two-stage) pivot controller, beyond the paper.

Stage 1 is the adaptive look-ahead (:class:`~slipkit.pivot.control.lookahead.AdaptiveLookahead`)
aimed short of the target; once the object rests, the touch estimate of the resting angle
decides whether to open again, gently (the slowest slip that starts), and re-close with a
small lead when touch says the target is reached; up to ``max_corrections`` times, never
after an overshoot (gravity turns one way only), never when stage 1 neither turned nor slid
(it is stuck at the gripper's least grip), never below the grip a slide was caught at (times
the protocol's ``slide_margin``), and never once the drop guard's slide budget for the trial is spent or it
re-closed ``max_drop_risks`` times (each correction is a new phase of the guard). A
correction's grip tightens while the touch speed exceeds ``max_correction_speed_deg_s`` (the
governor). When slip control has ended more than ``wrist_tolerance_deg`` off the target
(short, or past it), the wrist recovery turns the end-effector by the difference with the
grip closed (:class:`~slipkit.pivot.control.protocol.ToolTurned`). Everything it reads is
touch, the finger encoder and the end-effector's own angle. Measured lead times and
residuals are in the docs, not here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.control import Action, Done
from slipkit.pivot.control.lookahead import AdaptiveLookahead, LookaheadFit, predicted_speed_deg_s
from slipkit.pivot.control.protocol import (
    CorrectionRecord,
    CorrectionStarted,
    DropRisk,
    Loosened,
    PivotDiagnostics,
    PivotProtocol,
    ToolTurned,
)
from slipkit.pivot.interface import CLOSING_MAX, CONTROL_DT_S

__all__ = ["CorrectiveConfig", "CorrectiveLookahead"]


@dataclass(frozen=True)
class CorrectiveConfig:
    """The corrective (two-stage) controller: stage 1 short of the target, then gentle
    touch-guided corrections. Everything it reads is touch and the finger encoder."""

    margin_deg: float = param(
        9.0, unit="deg", ge=0.0, le=60.0, doc="Stage 1 aims this far short of the target."
    )
    margin_steps: float = param(
        4.0,
        ge=0.0,
        le=20.0,
        doc="... or this many control periods at the predicted speed, if larger: stage 1's "
        "error grows with the speed.",
    )
    tolerance_deg: float = param(
        2.0,
        unit="deg",
        gt=0.0,
        le=30.0,
        doc="Correct again only if target - touch estimate at rest exceeds this.",
    )
    max_corrections: int = param(4, ge=0, le=10, doc="Corrections at most.")
    settle_window_s: float = param(
        0.15,
        unit="s",
        gt=0.0,
        le=2.0,
        doc="At rest = the touch estimate stayed within rest_band_deg over this window.",
    )
    rest_band_deg: float = param(
        1.0, unit="deg", gt=0.0, le=10.0, doc="Spread of the estimate that counts as rest."
    )
    min_settle_s: float = param(
        0.25, unit="s", ge=0.0, le=5.0, doc="Wait at least this long after a re-close."
    )
    max_settle_s: float = param(
        1.0, unit="s", gt=0.0, le=10.0, doc="Decide anyway after this long after a re-close."
    )
    tighter_counts: int = param(
        2,
        ge=0,
        le=20,
        doc="A correction first opens to the grip that started stage 1's slip, scaled by the "
        "gravity torque (sin(rest) / sin(start), see scale_by_gravity), plus this many counts "
        "tighter, then loosens as the protocol does (exponentially, while touch sees no "
        "turn) until the slip restarts.",
    )
    scale_by_gravity: bool = param(
        True,
        doc="Scale the correction's opening force by sin(rest estimate) / sin(start angle): "
        "the friction torque that holds the bar is proportional to the grip force, the "
        "gravity torque to the sine of the angle.",
    )
    loosen_time_constant_s: float = param(
        0.6,
        unit="s",
        gt=0.0,
        le=10.0,
        doc="A correction loosens as the protocol does, slower: the grip offset decays as "
        "exp(-t / this) while touch sees no turn (the object rests near the target and a "
        "fast restart would overshoot).",
    )
    restart_deg: float = param(
        1.5,
        unit="deg",
        gt=0.0,
        le=20.0,
        doc="Turn (touch) over the protocol's turn window that counts as a restarted slip.",
    )
    lead_s: float = param(
        0.2,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="Re-close when estimate + speed * lead_s * max(sin(estimate), 0.3) reaches the "
        "target: the loop and braking delay at the slow speed of a correction (the braking "
        "force must overcome the gravity torque, ~sin). Too long a lead stops short "
        "(corrected next time), too short overshoots (final).",
    )
    speed_window_s: float = param(
        0.05, unit="s", gt=0.0, le=1.0, doc="Touch speed = estimate change over this window."
    )
    smooth_frames: int = param(
        3,
        ge=1,
        le=15,
        doc="The re-close test reads the median of this many frames of the touch estimate "
        "(and its change): one frame's jump of the template match does not re-close.",
    )
    reference_delay_s: float = param(
        0.09,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="The loop delay (measured online, opening command to pressure drop) that "
        "lead_s and margin_steps were chosen at (the default world's median): a longer "
        "measured delay adds the difference to the lead and to stage 1's margin.",
    )
    adapt_lead: bool = param(
        True,
        doc="Update lead_s after each correction from what touch saw: (rest - estimate at "
        "the command) / speed at the command.",
    )
    accel_lead: bool = param(
        True,
        doc="A correction's re-close also looks ahead by half the touch-seen acceleration "
        "times the lead squared (at most doubling it): the object speeds up as the grip "
        "lets go, and the speed window lags.",
    )
    touch_backstop: bool = param(
        True,
        doc="Stage 1 re-closes when the touch estimate (median of smooth_frames frames) "
        "reaches its aim even if the model's predicted trajectory does not: a model that "
        "predicts an object low lets it swing past the target otherwise.",
    )
    max_drop_risks: int = param(
        3,
        ge=1,
        le=20,
        doc="No further correction once the drop guard has re-closed this many times in "
        "the trial: the object slides instead of turning at this grip and angle.",
    )
    max_correction_s: float = param(
        2.0,
        unit="s",
        gt=0.1,
        le=30.0,
        doc="Re-close after this long in a correction unless touch sees the object turning "
        "(a correction that never restarted, or stalled) ...",
    )
    max_turning_correction_s: float = param(
        6.0,
        unit="s",
        gt=0.1,
        le=30.0,
        doc="... and after this long in any case: a slow, steady turn (a grip held tight "
        "after a caught slide) goes on to the target instead of being cut into short "
        "corrections.",
    )

    max_correction_speed_deg_s: float = param(
        45.0,
        unit="deg/s",
        gt=0.0,
        le=1000.0,
        doc="A correction's governor: while the touch speed exceeds this, the grip offset "
        "grows by exp(dt / governor_time_constant_s) per control period. A long correction "
        "speeds up as gravity's torque grows with the angle, and a fast turn at a light "
        "grip is where an object starts to slide out faster than the drop guard sees.",
    )
    governor_time_constant_s: float = param(
        0.1, unit="s", gt=0.0, le=10.0, doc="How fast the governor tightens (see above)."
    )
    wrist_recovery: bool = param(
        True,
        doc="When slip control has ended (no further correction) and the touch estimate at "
        "rest is more than wrist_tolerance_deg off the target, short or past, the grip stays "
        "closed and the end-effector turns about the grasp axis by the difference: the held "
        "object turns with it, and the target is the object's angle to the floor (the "
        "paper's frame). Gravity turns the object one way only; the wrist turns both ways.",
    )
    wrist_tolerance_deg: float = param(
        2.0,
        unit="deg",
        gt=0.0,
        le=30.0,
        doc="The wrist turns only when |target - touch estimate at rest| exceeds this.",
    )
    max_wrist_deg: float = param(
        60.0,
        unit="deg",
        ge=0.0,
        le=180.0,
        doc="The wrist recovery turns the end-effector at most this far in total.",
    )
    max_wrist_turns: int = param(
        2, ge=0, le=10, doc="Wrist turns at most (each followed by a new rest estimate)."
    )
    wrist_speed_deg_s: float = param(
        30.0,
        unit="deg/s",
        gt=0.0,
        le=180.0,
        doc="The wrist turn's set point moves at this speed (a slow turn: the closed grip "
        "holds the object against the turn's inertia).",
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.max_settle_s < self.min_settle_s:
            raise ConfigError("corrective.max_settle_s must be >= corrective.min_settle_s")
        if self.max_turning_correction_s < self.max_correction_s:
            raise ConfigError(
                "corrective.max_turning_correction_s must be >= corrective.max_correction_s"
            )


def _gravity_factor(angle_deg: float) -> float:
    return max(math.sin(math.radians(angle_deg)), 0.3)


class CorrectiveLookahead(AdaptiveLookahead):
    """Two-stage pivot: the adaptive look-ahead aims ``margin_deg`` short, then corrections.

    Phases: hold -> slip (stage 1, aim = target - margin) -> settle (wait for rest, by
    touch) -> ``correct`` (gentle opening, loosened a count at a time while touch sees no
    turn; re-close when estimate + speed * lead reaches the target) -> settle ... -> done.
    A correction starts only while the touch estimate at rest is more than
    ``tolerance_deg`` short of the target: past the target it stops for good. Emits
    :class:`~slipkit.core.control.Done` when it decides to stop, not at stage 1's re-close.
    """

    name = "model_corrective"

    def __init__(
        self,
        model,
        fit: LookaheadFit,
        config: CorrectiveConfig | None = None,
        protocol: PivotProtocol | None = None,
    ) -> None:
        super().__init__(model, fit, protocol)
        self.config = config or CorrectiveConfig()

    def reset(
        self, target_deg: float, initial_deg: float, open_position: int | None = None
    ) -> None:
        super().reset(target_deg, initial_deg, open_position)
        self.final_target_deg = float(target_deg)
        self.target_deg = float(target_deg) - self.config.margin_deg  # stage 1's aim
        self.corrections = 0
        self.drop_risks = 0  # drop-guard re-closes in this trial
        self.lead_s = self.config.lead_s
        self.rest_estimates_deg: list[float] = []
        self.correction_log: list[CorrectionRecord] = []
        self._history: list[tuple[float, float]] = []
        self._t_phase = math.nan
        self._grip = self.open_position
        self.initial_deg = float(initial_deg)
        self.wrist_turns = 0
        self.wrist_turn_deg = 0.0
        self._ee_deg = math.nan  # the end-effector angle of the last observation
        self._wrist: tuple[float, float, float] | None = None  # (t0, from, to) of a turn

    def diagnostics(self) -> PivotDiagnostics:
        base = super().diagnostics()
        return PivotDiagnostics(
            **{
                **base.__dict__,
                "corrections": self.corrections,
                "rest_estimates_deg": tuple(self.rest_estimates_deg),
                "correction_log": tuple(self.correction_log),
                "wrist_turns": self.wrist_turns,
                "wrist_turn_deg": self.wrist_turn_deg,
            }
        )

    def _extra_delay_s(self) -> float:
        """How much longer the loop delay measured online is than ``reference_delay_s``."""
        d = self.response_delay_s
        return max(d - self.config.reference_delay_s, 0.0) if math.isfinite(d) else 0.0

    def _lead(self, angle_deg: float) -> float:
        return self.lead_s * _gravity_factor(angle_deg) + self._extra_delay_s()

    def should_close(self, obs, t_since_open: float) -> bool:
        """Stage 1: the adaptive rule, aimed short by the larger of the two margins."""
        v = self.predict(obs)
        if v is None:
            return True  # a fault: re-close now (ModelController.step reports it)
        speed = predicted_speed_deg_s(v)
        c = self.config
        ahead_s = c.margin_steps * CONTROL_DT_S + self._extra_delay_s()
        self.target_deg = self.final_target_deg - max(c.margin_deg, ahead_s * max(speed, 0.0))
        if c.touch_backstop and self._touch_past_aim(ahead_s):
            return True  # touch says the object is past stage 1's aim, whatever the model says
        return self.crosses(v, speed)

    def _touch_past_aim(self, ahead_s: float) -> bool:
        """The median of the last ``smooth_frames`` touch estimates reached stage 1's aim,
        with the margin from the touch-seen speed if that is the larger."""
        now = [a for _, a in self._history[-self.config.smooth_frames :]]
        if not now:
            return False
        touch_speed = max(self.touch_speed_deg_s(), 0.0)
        aim = min(self.target_deg, self.final_target_deg - ahead_s * touch_speed)
        return float(np.median(now)) >= aim

    def _correction_offset(self, rest_deg: float) -> float:
        """A correction's first grip offset (counts beyond the fingers' position): the grip
        stage 1 slipped at, scaled by the gravity torque at the rest angle over that at the
        slip's start, plus ``tighter_counts``."""
        c = self.config
        offset = self.slip_offset if math.isfinite(self.slip_offset) else self.slide_offset
        if c.scale_by_gravity:
            s0 = self._slip_sin
            if not math.isfinite(s0):
                s0 = max(math.sin(math.radians(self.initial_deg)), 0.05)
            s1 = max(math.sin(math.radians(rest_deg)), 0.05)
            offset = offset * s1 / s0
        return max(offset + c.tighter_counts, self.slide_offset)

    def _smoothed(self, t: float) -> tuple[float, float]:
        """(estimate, speed) from touch at time ``t`` (the latest frame at or before it),
        robust to single-frame jumps of the estimate: the median of the last
        ``smooth_frames`` frames, and the speed between that and the same median
        ``speed_window_s`` earlier."""
        n = self.config.smooth_frames
        w = self.config.speed_window_s
        upto = [(tt, a) for tt, a in self._history if tt <= t + 1e-9]
        now = [a for _, a in upto[-n:]]
        est = float(np.median(now)) if now else self.estimate_deg
        then = [a for tt, a in upto if tt <= t - w + 1e-9][-n:]
        if len(then) < 1 or len(upto) < 2:
            return est, 0.0
        # both medians lag by the same (n - 1) / 2 frames
        return est, (est - float(np.median(then))) / w

    def _window_turn_deg(self) -> float:
        """Turn of the touch estimate over the last turn window (medians of five frames at
        both ends). Unlike the protocol's search, never from the hold: stage 1 may have
        re-closed (the drop guard) before its search saw the slip start."""
        r = self._recent
        return float(np.median([a for _, a in r[-5:]]) - np.median([a for _, a in r[:5]]))

    def _at_rest(self, t: float) -> bool:
        w = self.config.settle_window_s
        past = [a for tt, a in self._history if tt >= t - w - 1e-9]
        return (
            bool(past)
            and self._history[0][0] <= t - w
            and max(past) - min(past) <= (self.config.rest_band_deg)
        )

    def step(self, obs) -> Action[int]:
        self._ee_deg = float(obs.ee_angle_deg)
        if self.phase in ("hold", "slip"):
            return self._stage_one(obs)
        self.sense(obs)
        t = obs.time_s
        self._history.append((t, self.estimate_deg))
        self._history = [(tt, a) for tt, a in self._history if tt >= t - 1.0]
        w = self.protocol.turn_window_s
        self._recent = [(tt, a) for tt, a in self._history if tt >= t - w - 1e-9]
        if self.phase == "settle":
            return self._settle(t)
        if self.phase == "correct":
            return self._correct(t)
        if self.phase == "wrist":
            return self._turn_wrist(t)
        return Action()

    def _stage_one(self, obs) -> Action[int]:
        action = super().step(obs)
        self._history.append((obs.time_s, self.estimate_deg))
        if self.phase != "closed":
            return action
        # stage 1 re-closed: not done yet, wait for rest and decide on a correction
        self.drop_risks += any(isinstance(e, DropRisk) for e in action.events)
        self.phase, self._t_phase = "settle", obs.time_s
        return Action(action.command, tuple(e for e in action.events if not isinstance(e, Done)))

    def _adapt_lead(self, rest: float) -> None:
        c = self.config
        last = self.correction_log[-1]
        if last.speed_deg_s > 5.0:
            measured = (rest - last.estimate_deg) / last.speed_deg_s - self._extra_delay_s()
            measured /= _gravity_factor(last.estimate_deg)
            # never below half the configured lead (overshoots cannot be undone), never
            # above 1.5x it or 0.3 s, whichever is longer
            self.lead_s = float(
                np.clip(0.5 * (self.lead_s + measured), 0.5 * c.lead_s, max(0.3, 1.5 * c.lead_s))
            )

    def _settle(self, t: float) -> Action[int]:
        c = self.config
        waited = t - self._t_phase
        if waited < c.min_settle_s or (waited < c.max_settle_s and not self._at_rest(t)):
            return Action()
        if not self.arm_motion.steady(t):  # hook: arm_motion (no correction while it accelerates)
            return Action()
        w = c.settle_window_s
        rest = float(np.median([a for tt, a in self._history if tt >= t - w - 1e-9]))
        self.rest_estimates_deg.append(rest)
        if self.correction_log and c.adapt_lead:
            self._adapt_lead(rest)
        if (
            self.wrist_turns == 0  # slip corrections only before the wrist has turned
            and self.final_target_deg - rest > c.tolerance_deg
            and self.corrections < c.max_corrections
            and not self.drop_guard.spent
            and self.drop_risks < c.max_drop_risks
            # stage 1 never turned and never slid: it is stuck at the least grip
            and (math.isfinite(self.t_slip) or self.slide_offset > 0.0)
        ):
            self.corrections += 1
            self.phase, self._t_phase = "correct", t
            self._loosened = 0
            self.drop_guard.new_phase()
            self._offset = self._correction_offset(rest)
            self._grip = min(self._loosened_position(), CLOSING_MAX - 1)
            self._turning = False
            return Action(self._grip, (CorrectionStarted(t, self._grip, rest),))
        # the wrist only once the object rests in the closed grip (one that still creeps
        # there cannot be set by turning the tool)
        turn = self._wrist_turn(rest) if self._at_rest(t) else 0.0
        if turn != 0.0:
            self.wrist_turns += 1
            self.wrist_turn_deg += turn
            self.phase, self._t_phase = "wrist", t
            self._wrist = (t, self._ee_deg, self._ee_deg + turn)
            return self._turn_wrist(t)
        self.phase = "done"
        return Action(None, (Done(t),))

    def _wrist_turn(self, rest: float) -> float:
        """The wrist recovery's next turn (deg, 0: none): the target minus the rest
        estimate, within what is left of ``max_wrist_deg``."""
        c = self.config
        error = self.final_target_deg - rest
        if (
            not c.wrist_recovery
            or abs(error) <= c.wrist_tolerance_deg
            or self.wrist_turns >= c.max_wrist_turns
            or not math.isfinite(self._ee_deg)
        ):
            return 0.0
        left = c.max_wrist_deg - abs(self.wrist_turn_deg)
        return float(np.clip(error, -left, left)) if left > 0.0 else 0.0

    def _turn_wrist(self, t: float) -> Action[int]:
        """Move the end-effector's set point towards the turn's goal at ``wrist_speed_deg_s``,
        the grip closed; settle (and decide again) once the measured angle is there."""
        t0, start, goal = self._wrist
        step = self.config.wrist_speed_deg_s * (t - t0)
        point = goal if abs(goal - start) <= step else start + math.copysign(step, goal - start)
        events = (ToolTurned(t, point),)
        arrived = point == goal and abs(self._ee_deg - goal) <= 0.5
        # an arm that does not follow: decide from where it is a second after the set point
        late = t - t0 > abs(goal - start) / self.config.wrist_speed_deg_s + 1.0
        if arrived or late:
            self.phase, self._t_phase = "settle", t
        return Action(self.protocol.close_position, events)

    def _correct(self, t: float) -> Action[int]:
        c = self.config
        est, speed = self._smoothed(t)
        speed = max(speed, 0.0)
        lead = self._lead(est)
        ahead = speed * lead
        if c.accel_lead:
            # the object speeds up as the grip lets go: the speed the median window sees
            # lags, so add half the touch-seen acceleration times the lead squared (at
            # most doubling the look-ahead)
            _, before = self._smoothed(t - c.speed_window_s)
            accel = max((speed - max(before, 0.0)) / c.speed_window_s, 0.0)
            ahead += min(0.5 * accel * lead * lead, ahead)
        reach = est + ahead >= self.final_target_deg
        # the guard from one turn window after the correction's opening on: the grip's own
        # step is what the dynamic channels feel first
        settled = t - self._t_phase > self.protocol.turn_window_s
        risk = self.drop_risk() if settled else ""
        in_phase = t - self._t_phase
        timed_out = in_phase >= c.max_turning_correction_s or (
            in_phase >= c.max_correction_s and not self._turning
        )
        if reach or risk or timed_out:
            self.correction_log.append(
                CorrectionRecord(t, est, speed, self._lead(est), self._loosened)
            )
            self.phase, self._t_phase = "settle", t
            events = (DropRisk(t, risk),) if risk else ()
            if risk:
                self.drop_risks += 1
                self.note_slide()
            return Action(self.protocol.close_position, (*events, self._reclosed(t)))
        # the protocol's loosening: while touch sees no turn the grip offset decays
        # exponentially; when the turn restarts it steps back by the backoff
        p = self.protocol
        turning = t - self._t_phase > p.turn_window_s and self._window_turn_deg() >= c.restart_deg
        if turning and not self._turning:
            self._offset *= math.exp(p.backoff_s / c.loosen_time_constant_s)
        elif not turning and self.arm_motion.steady(t):  # hook: arm_motion
            self._offset *= math.exp(-CONTROL_DT_S / c.loosen_time_constant_s)
        if speed > c.max_correction_speed_deg_s:  # the governor
            self._offset *= math.exp(CONTROL_DT_S / c.governor_time_constant_s)
        self._offset = max(self._offset, self.slide_offset)
        self._turning = turning
        grip = self._loosened_position()
        if grip == self._grip:
            return Action()
        events = ()
        if grip < self._grip:
            self._loosened += self._grip - grip
            events = (Loosened(t, grip),)
        self._grip = grip
        return Action(grip, events)
