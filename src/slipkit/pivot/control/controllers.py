"""Pivot-to-angle controllers (paper 000), touch-only and hardware-ready.

Every controller runs the same protocol: hold, open the gripper slightly so the object
slips under gravity (opening one more count if it has not started to turn), and re-close
at the moment its rule says the object will come to rest at the target. They differ only
in that rule:

* :class:`OpenLoopTiming`: close a fixed time after the opening, learned from the
  demonstrations (the median time the labels took to reach the target);
* :class:`ReactiveClose`: close when the current touch estimate of the angle reaches the
  target (no look-ahead);
* :class:`FixedLookahead`: the paper's controller: close when the model's prediction
  ``lookahead_steps`` ahead reaches the target;
* :class:`AdaptiveLookahead`: the paper's future work: the look-ahead that compensates
  the latencies (sensing, command, finger travel, stopping) is not fixed but a function of
  the predicted angular speed, calibrated from trials (:func:`fit_lookahead`);
* :class:`CorrectiveLookahead` (beyond the paper): two stages. The adaptive rule aims
  ``margin_deg`` short of the target; once the object rests, the touch estimate of the
  resting angle decides whether to open again, gently (the slowest slip that starts), and
  re-close with a small lead when touch says the target is reached; up to
  ``max_corrections`` times, never after an overshoot (gravity turns one way only).

The controllers import neither MuJoCo nor torch: observations are
:class:`~slipkit.pivot.interface.PivotObservation`-like objects (taxels_kpa,
dynamic, ee_angle_deg, grip_closing, time_s) and the model is anything with
``predict(x60) -> v20`` (e.g. :class:`slipkit.pivot.model.runtime.PredictiveModel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.pivot.control.estimation import StripeTemplateMatcher, TactileAngleTracker

__all__ = [
    "PivotProtocol",
    "PivotController",
    "OpenLoopTiming",
    "ReactiveClose",
    "FixedLookahead",
    "AdaptiveLookahead",
    "CorrectiveConfig",
    "CorrectiveLookahead",
    "LookaheadFit",
    "fit_lookahead",
    "predicted_crossing_step",
]

_DT = 0.01
_MATCHER: StripeTemplateMatcher | None = None


def _matcher() -> StripeTemplateMatcher:
    global _MATCHER
    if _MATCHER is None:
        _MATCHER = StripeTemplateMatcher()
    return _MATCHER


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
        255, ge=0, le=255, doc="Closing value of the re-close (255: as hard as possible)."
    )

    def __post_init__(self) -> None:
        validate(self)


class PivotController:
    """Base: the protocol; subclasses implement :meth:`should_close`."""

    name = "base"

    def __init__(self, protocol: PivotProtocol | None = None) -> None:
        self.protocol = protocol or PivotProtocol()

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

    def step(self, obs) -> int | None:
        """One 100 Hz observation in, a gripper closing value (or None: unchanged) out."""
        self.estimate_deg = self.tracker.update(obs.taxels_kpa, obs.ee_angle_deg)
        p = self.protocol
        t = obs.time_s
        pressure = float(np.sum(obs.taxels_kpa))
        if (
            self.phase == "slip"
            and math.isnan(self.response_delay_s)
            and pressure < 0.9 * self._hold_pressure
        ):
            # the loop's own latency, measured online: from the opening command to the
            # first frame whose total pressure shows the grip loosening
            self.response_delay_s = t - self.t_open
        if self.phase == "hold":
            self._hold_pressure = pressure
            if t >= p.hold_s:
                self.phase, self.t_open = "slip", t
                self._last_check, self._angle_at_check = t, self.estimate_deg
                return self.open_position
            return None
        if self.phase != "slip":
            return None
        if self.should_close(obs, t - self.t_open) or t - self.t_open >= p.max_slip_s:
            self.phase, self.t_close, self.angle_at_close = "closed", t, self.estimate_deg
            return p.close_position
        if t - self._last_check >= p.start_check_s:
            turned = self.estimate_deg - self._angle_at_check
            self._last_check, self._angle_at_check = t, self.estimate_deg
            if turned < p.start_min_deg and self.extra_counts < p.max_extra_counts:
                self.extra_counts += 1
                self.open_position -= 1
                return self.open_position
        return None

    def should_close(self, obs, t_since_open: float) -> bool:
        raise NotImplementedError


class OpenLoopTiming(PivotController):
    """Close a fixed time after the opening: ``close_time_s(target)`` from demonstrations."""

    name = "open_loop_timing"

    def __init__(self, targets_deg, close_times_s, protocol: PivotProtocol | None = None) -> None:
        super().__init__(protocol)
        order = np.argsort(targets_deg)
        self._targets = np.asarray(targets_deg, float)[order]
        self._times = np.asarray(close_times_s, float)[order]

    def close_time_s(self, target_deg: float) -> float:
        return float(np.interp(target_deg, self._targets, self._times))

    def should_close(self, obs, t_since_open: float) -> bool:
        return t_since_open >= self.close_time_s(self.target_deg)


class ReactiveClose(PivotController):
    """Close when the touch estimate reaches the target (no look-ahead)."""

    name = "reactive"

    def should_close(self, obs, t_since_open: float) -> bool:
        return self.estimate_deg >= self.target_deg


def predicted_crossing_step(v: np.ndarray, target_deg: float) -> float:
    """Fractional step (1-based) at which the prediction first reaches the target; inf if never."""
    above = np.nonzero(v >= target_deg)[0]
    if len(above) == 0:
        return math.inf
    k = int(above[0])
    if k == 0:
        return 1.0
    frac = (target_deg - v[k - 1]) / max(v[k] - v[k - 1], 1e-9)
    return k + float(frac)


class _ModelController(PivotController):
    def __init__(self, model, protocol: PivotProtocol | None = None) -> None:
        super().__init__(protocol)
        self.model = model
        self.last_prediction: np.ndarray | None = None

    def predict(self, obs) -> np.ndarray:
        x = np.concatenate(
            [obs.taxels_kpa.ravel(), obs.dynamic, [obs.ee_angle_deg, obs.grip_closing]]
        ).astype(np.float32)
        self.last_prediction = self.model.predict(x)
        return self.last_prediction


class FixedLookahead(_ModelController):
    """The paper's controller: close when the prediction ``lookahead_steps`` ahead reaches the target."""

    name = "model_fixed_lookahead"

    def __init__(
        self, model, lookahead_steps: float, protocol: PivotProtocol | None = None
    ) -> None:
        super().__init__(model, protocol)
        self.lookahead_steps = float(lookahead_steps)

    def should_close(self, obs, t_since_open: float) -> bool:
        v = self.predict(obs)
        return predicted_crossing_step(v, self.target_deg) <= self.lookahead_steps


@dataclass(frozen=True)
class LookaheadFit:
    """Look-ahead (steps) from the predicted speed, the measured loop delay and the target:
    ``a + b * speed + c * (delay - mean delay of the calibration) + shift(target)``.

    ``shift(target)`` is interpolated in a table of calibrated corrections (median per
    target bin); it absorbs what the first terms cannot: how braking depends on where the
    bar is (the gravity torque it must overcome) and where the predictions are biased.
    """

    intercept_steps: float
    slope_steps_per_deg_s: float
    fixed_steps: float
    n_trials: int
    delay_steps_per_s: float = 0.0
    mean_delay_s: float = 0.0
    shift_targets_deg: tuple[float, ...] = ()
    shift_steps: tuple[float, ...] = ()

    @classmethod
    def from_dict(cls, d: dict) -> LookaheadFit:
        return cls(
            **{
                **d,
                "shift_targets_deg": tuple(d.get("shift_targets_deg", ())),
                "shift_steps": tuple(d.get("shift_steps", ())),
            }
        )

    def steps(
        self, speed_deg_s: float, delay_s: float = math.nan, target_deg: float | None = None
    ) -> float:
        k = self.intercept_steps + self.slope_steps_per_deg_s * speed_deg_s
        if math.isfinite(delay_s):
            k += self.delay_steps_per_s * (delay_s - self.mean_delay_s)
        if target_deg is not None and self.shift_targets_deg:
            k += float(np.interp(target_deg, self.shift_targets_deg, self.shift_steps))
        return float(np.clip(k, 0.0, 40.0))


def predicted_speed_deg_s(v: np.ndarray) -> float:
    """Angular speed over the first steps of a prediction."""
    return float((v[4] - v[0]) / (4 * _DT))


def _extend(v: np.ndarray, steps: float) -> np.ndarray:
    """The prediction, extended linearly beyond its horizon (for long latencies)."""
    n = int(math.ceil(steps)) - len(v)
    if n <= 0:
        return v
    slope = v[-1] - v[-2]
    return np.concatenate([v, v[-1] + slope * np.arange(1, n + 1)])


class AdaptiveLookahead(_ModelController):
    """Close when the prediction, ``fit.steps(predicted speed)`` ahead, reaches the target."""

    name = "model_adaptive_lookahead"

    def __init__(self, model, fit: LookaheadFit, protocol: PivotProtocol | None = None) -> None:
        super().__init__(model, protocol)
        self.fit = fit

    def should_close(self, obs, t_since_open: float) -> bool:
        v = self.predict(obs)
        k = self.fit.steps(predicted_speed_deg_s(v), self.response_delay_s, self.target_deg)
        return predicted_crossing_step(_extend(v, k), self.target_deg) <= k


def effective_lookahead(v_at_close: np.ndarray, final_deg: float) -> float:
    """The fractional step of the prediction made at the re-close command that equals the
    angle where the object came to rest: the latency the controller should have used."""
    ext = _extend(v_at_close, 60)
    return predicted_crossing_step(ext, final_deg)


def fit_lookahead(records: list[tuple], min_regression_trials: int = 40) -> LookaheadFit:
    """Fit the look-ahead against the predicted speed and the measured loop delay.

    Args:
        records: (prediction at the re-close command, angle at rest, measured loop delay
            in s or nan) per calibration trial; the rest angle is what the robot measures
            once stopped (its accelerometer at rest or its touch estimate), never
            simulator truth.
    """
    ks, speeds, delays = [], [], []
    for rec in records:
        v, final = np.asarray(rec[0], float), rec[1]
        delay = rec[2] if len(rec) > 2 else math.nan
        k = effective_lookahead(v, final)
        if math.isfinite(k) and k > 0:
            ks.append(k)
            speeds.append(predicted_speed_deg_s(v))
            delays.append(delay)
    if len(ks) < 4:
        raise ValueError("too few usable calibration trials to fit the look-ahead")
    ks_a, sp, dl = np.asarray(ks), np.asarray(speeds), np.asarray(delays)
    have_delay = np.isfinite(dl)
    mean_delay = float(np.mean(dl[have_delay])) if have_delay.sum() >= 4 else 0.0
    if len(ks) < min_regression_trials:
        # too few trials to regress: the physical prior, one more step of look-ahead for
        # every control period of extra loop delay, around the median look-ahead
        return LookaheadFit(
            intercept_steps=float(np.median(ks_a)),
            slope_steps_per_deg_s=0.0,
            fixed_steps=float(np.median(ks_a)),
            n_trials=len(ks),
            delay_steps_per_s=1.0 / _DT if have_delay.sum() >= 4 else 0.0,
            mean_delay_s=mean_delay,
        )
    use_delay = have_delay.sum() >= 4 and np.std(dl[have_delay]) > 1e-6
    if use_delay:
        keep0 = have_delay
        design = np.column_stack([np.ones(keep0.sum()), sp[keep0], dl[keep0] - mean_delay])
        target = ks_a[keep0]
    else:
        design = np.column_stack([np.ones(len(ks_a)), sp])
        target = ks_a
    coef = np.linalg.lstsq(design, target, rcond=None)[0]
    # robust: refit without the worst 10 % of the residuals
    resid = np.abs(target - design @ coef)
    keep = resid <= np.quantile(resid, 0.9)
    if keep.sum() >= design.shape[1] + 1:
        coef = np.linalg.lstsq(design[keep], target[keep], rcond=None)[0]
    return LookaheadFit(
        intercept_steps=float(coef[0]),
        slope_steps_per_deg_s=float(coef[1]),
        fixed_steps=float(np.median(ks_a)),
        n_trials=len(ks),
        delay_steps_per_s=float(coef[2]) if use_delay else 0.0,
        mean_delay_s=mean_delay,
    )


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
        "error grows with the speed (its look-ahead residual is 1.6-3.9 steps).",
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
        "tighter, then loosens one count per step_s until the slip restarts.",
    )
    scale_by_gravity: bool = param(
        True,
        doc="Scale the correction's opening force by sin(rest estimate) / sin(start angle): "
        "the friction torque that holds the bar is proportional to the grip force, the "
        "gravity torque to the sine of the angle.",
    )
    step_s: float = param(
        0.1,
        unit="s",
        gt=0.0,
        le=5.0,
        doc="Loosen one count per this period until touch sees the slip restart.",
    )
    max_loosen_counts: int = param(
        30, ge=0, le=100, doc="Counts of loosening at most in one correction."
    )
    restart_deg: float = param(
        1.0, unit="deg", gt=0.0, le=20.0, doc="Turn (touch) that counts as a restarted slip."
    )
    lead_s: float = param(
        0.2,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="Re-close when estimate + speed * lead_s * max(sin(estimate), 0.3) reaches the "
        "target: the loop and braking delay at the slow speed of a correction. The braking "
        "force must overcome the gravity torque (~sin): measured 0.03-0.06 s at 40 deg, "
        "0.13-0.16 s at 100-130 deg, 0.01-0.08 s at 155-160 deg. "
        "Too long a lead stops short (corrected next time), too short overshoots (final).",
    )
    speed_window_s: float = param(
        0.05, unit="s", gt=0.0, le=1.0, doc="Touch speed = estimate change over this window."
    )
    adapt_lead: bool = param(
        True,
        doc="Update lead_s after each correction from what touch saw: (rest - estimate at "
        "the command) / speed at the command.",
    )
    max_correction_s: float = param(
        2.0, unit="s", gt=0.1, le=30.0, doc="Re-close anyway after this long in a correction."
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.max_settle_s < self.min_settle_s:
            raise ConfigError("corrective.max_settle_s must be >= corrective.min_settle_s")


class CorrectiveLookahead(AdaptiveLookahead):
    """Two-stage pivot: the adaptive look-ahead aims ``margin_deg`` short, then corrections.

    Phases: hold -> slip (stage 1, aim = target - margin) -> settle (wait for rest, by
    touch) -> ``correct`` (gentle opening, loosened a count at a time while touch sees no
    turn; re-close when estimate + speed * lead reaches the target) -> settle ... -> done. A correction starts only while the touch estimate at rest is
    more than ``tolerance_deg`` short of the target: past the target it stops for good.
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

    def reset(self, target_deg: float, initial_deg: float, open_position: int) -> None:
        super().reset(target_deg, initial_deg, open_position)
        self.final_target_deg = float(target_deg)
        self.target_deg = float(target_deg) - self.config.margin_deg  # stage 1's aim
        self.first_open_position = int(open_position)
        self.corrections = 0
        self.lead_s = self.config.lead_s
        self.rest_estimates_deg: list[float] = []
        self.correction_log: list[dict] = []
        self._history: list[tuple[float, float]] = []
        self._t_phase = math.nan
        self._grip = open_position
        self.t_last_close = math.nan
        self.t_done = math.nan
        self.initial_deg = float(initial_deg)
        self._contact = math.nan

    @staticmethod
    def _gravity_factor(angle_deg: float) -> float:
        return max(math.sin(math.radians(angle_deg)), 0.3)

    def _lead(self, angle_deg: float) -> float:
        return self.lead_s * self._gravity_factor(angle_deg)

    def should_close(self, obs, t_since_open: float) -> bool:
        """Stage 1: the adaptive rule, aimed short by the larger of the two margins."""
        v = self.predict(obs)
        speed = predicted_speed_deg_s(v)
        c = self.config
        self.target_deg = self.final_target_deg - max(
            c.margin_deg, c.margin_steps * max(speed, 0.0) * _DT
        )
        k = self.fit.steps(speed, self.response_delay_s, self.target_deg)
        return predicted_crossing_step(_extend(v, k), self.target_deg) <= k

    def _correction_grip(self, rest_deg: float) -> int:
        """The first closing value of a correction: the grip force that let stage 1 slip
        (counts beyond the contact position measured at the hold), scaled by the gravity
        torque at the rest angle, plus ``tighter_counts``."""
        c = self.config
        offset = self.open_position - self._contact  # stage 1's slipping grip (last count)
        if c.scale_by_gravity and math.isfinite(self._contact):
            s0 = max(math.sin(math.radians(self.initial_deg)), 0.05)
            s1 = max(math.sin(math.radians(rest_deg)), 0.05)
            offset = offset * s1 / s0
        if not math.isfinite(self._contact):
            return int(np.clip(self.open_position + c.tighter_counts, 0, 254))
        return int(np.clip(round(self._contact + offset) + c.tighter_counts, 0, 254))

    @property
    def busy(self) -> bool:
        """True while the controller may still move the object (the trial must go on)."""
        return self.phase not in ("closed", "done")

    def _speed(self, t: float) -> float:
        w = self.config.speed_window_s
        past = [(tt, a) for tt, a in self._history if tt >= t - w - 1e-9]
        if len(past) < 2 or past[-1][0] - past[0][0] <= 0:
            return 0.0
        return (past[-1][1] - past[0][1]) / (past[-1][0] - past[0][0])

    def _at_rest(self, t: float) -> bool:
        w = self.config.settle_window_s
        past = [a for tt, a in self._history if tt >= t - w - 1e-9]
        return (
            bool(past)
            and self._history[0][0] <= t - w
            and max(past) - min(past) <= (self.config.rest_band_deg)
        )

    def step(self, obs) -> int | None:
        if self.phase in ("hold", "slip"):
            if self.phase == "hold":
                self._contact = float(obs.grip_closing)  # the fingers' position at the hold
            cmd = super().step(obs)
            self._history.append((obs.time_s, self.estimate_deg))
            if self.phase == "closed":  # stage 1 re-closed
                self.phase, self._t_phase, self.t_last_close = "settle", obs.time_s, obs.time_s
            return cmd
        self.estimate_deg = self.tracker.update(obs.taxels_kpa, obs.ee_angle_deg)
        t = obs.time_s
        self._history.append((t, self.estimate_deg))
        self._history = [(tt, a) for tt, a in self._history if tt >= t - 1.0]
        c, p = self.config, self.protocol
        target = self.final_target_deg
        if self.phase == "settle":
            waited = t - self._t_phase
            if waited < c.min_settle_s or (waited < c.max_settle_s and not self._at_rest(t)):
                return None
            w = c.settle_window_s
            rest = float(np.median([a for tt, a in self._history if tt >= t - w - 1e-9]))
            self.rest_estimates_deg.append(rest)
            if self.correction_log and c.adapt_lead:
                last = self.correction_log[-1]
                if last["speed_deg_s"] > 5.0:
                    measured = (rest - last["estimate_deg"]) / last["speed_deg_s"]
                    measured /= self._gravity_factor(last["estimate_deg"])
                    # never below half the configured lead (overshoots cannot be undone),
                    # never above 1.5x it or 0.3 s, whichever is longer
                    self.lead_s = float(
                        np.clip(
                            0.5 * (self.lead_s + measured),
                            0.5 * c.lead_s,
                            max(0.3, 1.5 * c.lead_s),
                        )
                    )
            if target - rest > c.tolerance_deg and self.corrections < c.max_corrections:
                self.corrections += 1
                self.phase, self._t_phase = "correct", t
                self._loosened = 0
                self._angle_at_open = rest
                self._last_loosen = t
                self._grip = self._correction_grip(rest)
                return self._grip
            self.phase, self.t_done = "done", t
            return None
        if self.phase == "correct":
            speed = max(self._speed(t), 0.0)
            reach = self.estimate_deg + speed * self._lead(self.estimate_deg) >= target
            if reach or t - self._t_phase >= c.max_correction_s:
                self.correction_log.append(
                    {
                        "t_s": t,
                        "estimate_deg": self.estimate_deg,
                        "speed_deg_s": speed,
                        "lead_s": self._lead(self.estimate_deg),
                        "loosened_counts": self._loosened,
                    }
                )
                self.phase, self._t_phase, self.t_last_close = "settle", t, t
                return p.close_position
            if t - self._last_loosen >= c.step_s:
                # the protocol's start assist, finer: one count looser per step_s for as
                # long as touch sees less than restart_deg of turn over the last step_s
                turned = self.estimate_deg - self._angle_at_open
                self._angle_at_open, self._last_loosen = self.estimate_deg, t
                if turned < c.restart_deg and self._loosened < c.max_loosen_counts:
                    self._loosened += 1
                    self._grip -= 1
                    return self._grip
        return None
