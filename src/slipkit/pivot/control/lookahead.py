"""The model's look-ahead controllers and their calibration.

* :class:`FixedLookahead`: the paper's controller: close when the model's prediction
  ``lookahead_steps`` ahead reaches the target;
* :class:`AdaptiveLookahead`: the paper's future work: the look-ahead that compensates the
  latencies (sensing, command, finger travel, stopping) is a function of the predicted
  angular speed and the loop delay measured online, calibrated from trials
  (:func:`fit_lookahead` -> :class:`LookaheadFit`).

The model is anything with ``predict(x60) -> v20`` (e.g.
:class:`slipkit.pivot.model.runtime.PredictiveModel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.control import Action, Done, Fault
from slipkit.pivot.control.protocol import PivotController, PivotProtocol
from slipkit.pivot.interface import CONTROL_DT_S

__all__ = [
    "FixedLookahead",
    "AdaptiveLookahead",
    "LookaheadFit",
    "fit_lookahead",
    "predicted_crossing_step",
    "predicted_speed_deg_s",
    "effective_lookahead",
    "extend_prediction",
]

_DT = CONTROL_DT_S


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


def predicted_speed_deg_s(v: np.ndarray) -> float:
    """Angular speed over the first steps of a prediction."""
    return float((v[4] - v[0]) / (4 * _DT))


def extend_prediction(v: np.ndarray, steps: float) -> np.ndarray:
    """The prediction, extended linearly beyond its horizon (for long latencies)."""
    if not math.isfinite(steps) or len(v) < 2:
        return v
    n = int(math.ceil(steps)) - len(v)
    if n <= 0:
        return v
    slope = v[-1] - v[-2]
    return np.concatenate([v, v[-1] + slope * np.arange(1, n + 1)])


def effective_lookahead(v_at_close: np.ndarray, final_deg: float) -> float:
    """The fractional step of the prediction made at the re-close command that equals the
    angle where the object came to rest: the latency the controller should have used."""
    return predicted_crossing_step(extend_prediction(v_at_close, 60), final_deg)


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

    def steps(
        self, speed_deg_s: float, delay_s: float = math.nan, target_deg: float | None = None
    ) -> float:
        k = self.intercept_steps + self.slope_steps_per_deg_s * speed_deg_s
        if math.isfinite(delay_s):
            k += self.delay_steps_per_s * (delay_s - self.mean_delay_s)
        if target_deg is not None and self.shift_targets_deg:
            k += float(np.interp(target_deg, self.shift_targets_deg, self.shift_steps))
        return float(np.clip(k, 0.0, 40.0))


class ModelController(PivotController):
    """A controller that asks the model for the next 20 angles every slip step.

    A prediction that is not finite (NaN or inf) is a fault, not an exception: the
    controller re-closes at once (the safe action, the protocol's ``close_position``) and
    says :class:`~slipkit.pivot.control.protocol.Reclosed`,
    :class:`~slipkit.core.control.Fault` and :class:`~slipkit.core.control.Done`; its
    phase becomes ``fault`` and it commands nothing more.

    A temporal model (``context_frames`` > 1: a frame stack or a recurrent model) sees
    every frame from the hold on (:meth:`sense` feeds it), so its context is the trial's;
    the paper's MLP sees the frame it predicts from.
    """

    def __init__(self, model, protocol: PivotProtocol | None = None, health=None) -> None:
        super().__init__(protocol, health)
        self.model = model
        self._temporal = int(getattr(model, "context_frames", 1)) > 1

    def reset(
        self, target_deg: float, initial_deg: float, open_position: int | None = None
    ) -> None:
        super().reset(target_deg, initial_deg, open_position)
        self.fault_reason = ""
        self._latest: np.ndarray | None = None
        if self._temporal:
            self.model.reset()

    def _inputs(self, obs) -> np.ndarray:
        return np.concatenate(
            [self.taxels.ravel(), self.dynamic, [obs.ee_angle_deg, obs.grip_closing]]
        ).astype(np.float32)

    def sense(self, obs) -> np.ndarray:
        taxels = super().sense(obs)
        if self._temporal:
            self._latest = np.asarray(self.model.predict_step(self._inputs(obs)), float).ravel()
        return taxels

    def predict(self, obs) -> np.ndarray | None:
        """The model's prediction on the repaired taxels (:meth:`sense`), or None (and a
        fault to report) if it is not finite."""
        if self._temporal:
            v = self._latest if self._latest is not None else np.full(1, np.nan)
        else:
            v = np.asarray(self.model.predict(self._inputs(obs)), dtype=float).ravel()
        if v.size < 5 or not np.all(np.isfinite(v)):
            self.fault_reason = f"the model's prediction is not finite at t = {obs.time_s:.2f} s"
            self.last_prediction = None
            return None
        self.last_prediction = v
        return v

    def step(self, obs) -> Action[int]:
        if self.phase == "fault":
            return Action()
        action = super().step(obs)
        if not self.fault_reason:
            return action
        # should_close said yes on the bad prediction: the re-close is the safe action
        self.phase = "fault"
        t = obs.time_s
        fault = Fault(t, self.fault_reason)
        return Action(self.protocol.close_position, (self._reclosed(t), fault, Done(t)))


class FixedLookahead(ModelController):
    """The paper's controller: close when the prediction ``lookahead_steps`` ahead reaches the target."""

    name = "model_fixed_lookahead"

    def __init__(
        self, model, lookahead_steps: float, protocol: PivotProtocol | None = None
    ) -> None:
        super().__init__(model, protocol)
        self.lookahead_steps = float(lookahead_steps)

    def should_close(self, obs, t_since_open: float) -> bool:
        v = self.predict(obs)
        return v is None or predicted_crossing_step(v, self.target_deg) <= self.lookahead_steps


class AdaptiveLookahead(ModelController):
    """Close when the prediction, ``fit.steps(predicted speed)`` ahead, reaches the target."""

    name = "model_adaptive_lookahead"

    def __init__(self, model, fit: LookaheadFit, protocol: PivotProtocol | None = None) -> None:
        super().__init__(model, protocol)
        self.fit = fit

    def crosses(self, v: np.ndarray, speed: float) -> bool:
        """True if ``v``, extended to the fitted look-ahead, reaches the current aim."""
        k = self.fit.steps(speed, self.response_delay_s, self.target_deg)
        return predicted_crossing_step(extend_prediction(v, k), self.target_deg) <= k

    def should_close(self, obs, t_since_open: float) -> bool:
        v = self.predict(obs)
        return v is None or self.crosses(v, predicted_speed_deg_s(v))


def _prior_fit(ks: np.ndarray, n_delays: int, mean_delay: float) -> LookaheadFit:
    # too few trials to regress: the physical prior, one more step of look-ahead for every
    # control period of extra loop delay, around the median look-ahead
    return LookaheadFit(
        intercept_steps=float(np.median(ks)),
        slope_steps_per_deg_s=0.0,
        fixed_steps=float(np.median(ks)),
        n_trials=len(ks),
        delay_steps_per_s=1.0 / _DT if n_delays >= 4 else 0.0,
        mean_delay_s=mean_delay,
    )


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
        return _prior_fit(ks_a, int(have_delay.sum()), mean_delay)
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
