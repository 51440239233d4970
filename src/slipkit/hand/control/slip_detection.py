"""Slip detectors for the barometric hand of paper 001, behind one interface.

Every detector sees what the hand reports, one control period at a time: the integer
pressures ``(fingers, 9)`` and the motor loads, plus the controller's own knowledge of
whether it is tightening the grip right now (an efference copy, not a measurement).
``update`` returns True while the detector calls slip; ``score`` is the continuous value
behind the decision (``score > threshold``), which is what ROC curves sweep.

* :class:`ThresholdDetector`: the paper's method, "the real-time pressure values in the
  fingers were compared with previous pressure values [...] if the difference between
  these two values exceeds a predefined threshold T, it is characterized as a slip".
* :class:`FFTDetector`: the frequency-based method the paper tried first: band power of
  the pressure spectrum over a sliding window.
* :class:`PatternDetector`: spatio-temporal pattern over all used sensors of both fingers,
  normalised by the load so it works at light and firm grips and in any orientation:
  changes of the pressure *shape* (a uniform scaling, as the grip itself causes, is
  removed), fast fluctuations (stick-slip vibration) and unloading.
* :class:`LearnedDetector`: logistic regression (``learned``) or a one-hidden-layer tanh
  network (``mlp``) on a window of per-finger features (shape change, fluctuation, signed
  load change, centroid shift), trained on simulated grasps labelled by the true slip
  (:mod:`slipkit.hand.learn`); its score is the log-odds of slip. ``mlp-motor`` adds what
  the hand reports besides its barometers: each grasping finger's motor load (its relative
  change over 1 and 3 samples, its level) and motor position change, and whether the arm is
  moving (the robot's own state, an efference copy). This module holds the numpy runtime
  only.

The names of all detectors live here (:data:`DETECTOR_NAMES`). Pure numpy: nothing here
imports MuJoCo or torch.
"""

from __future__ import annotations

import abc
import collections
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.runs import write_text
from slipkit.hand.interface import CONTROL_DT_S, GRASP_FINGERS, N_FINGERS, N_PROXIMAL

__all__ = [
    "ThresholdConfig",
    "FFTConfig",
    "PatternConfig",
    "MotionGateConfig",
    "SlipDetector",
    "ThresholdDetector",
    "FFTDetector",
    "PatternDetector",
    "LearnedDetector",
    "LogisticModel",
    "PatternFeatures",
    "LearnedFeatures",
    "learned_feature_names",
    "FEATURE_SETS",
    "make_detector",
    "DETECTORS",
    "LEARNED_DETECTORS",
    "DETECTOR_NAMES",
]


def _sensor_slice(use_distal: bool) -> slice:
    return slice(None) if use_distal else slice(0, N_PROXIMAL)


@dataclass(frozen=True)
class ThresholdConfig:
    """The paper's difference-threshold detector."""

    threshold_counts: float = param(
        3.0,
        unit="counts",
        ge=0.0,
        le=1000.0,
        doc="T: slip when |p(t) - p(t - lag)| exceeds this on any used sensor. Lower T "
        "responds faster (the paper) and false-alarms more.",
    )
    lag_samples: int = param(1, ge=1, le=50, doc="Previous value compared with: samples back.")
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="Fingers whose sensors are used."
    )
    use_distal: bool = param(False, doc="Use the (unreliable) distal sensors too.")

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class FFTConfig:
    """The frequency-based detector the paper tried."""

    window_samples: int = param(32, ge=8, le=1024, doc="FFT window (32 = 128 ms at 250 Hz).")
    band_hz: tuple[float, ...] = param(
        (15.0, 125.0), unit="Hz", ge=0.0, le=10000.0, doc="Band whose power indicates slip."
    )
    threshold: float = param(
        0.5, unit="counts^2", ge=0.0, le=1e6, doc="Slip when the band power exceeds this."
    )
    sample_rate_hz: float = param(250.0, unit="Hz", gt=0.0, le=1e5, doc="Pressure sample rate.")
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="Fingers whose sensors are used."
    )
    use_distal: bool = param(False, doc="Use the (unreliable) distal sensors too.")

    def __post_init__(self) -> None:
        validate(self)
        if len(self.band_hz) != 2 or self.band_hz[0] >= self.band_hz[1]:
            raise ConfigError("fft.band_hz must be (low, high) with low < high")


@dataclass(frozen=True)
class PatternConfig:
    """The orientation-independent spatio-temporal detector."""

    threshold: float = param(1.2, ge=0.0, le=1000.0, doc="Slip when the score exceeds this.")
    window_samples: int = param(3, ge=1, le=50, doc="Samples averaged into the score.")
    jerk_weight: float = param(0.5, ge=0.0, le=100.0, doc="Weight of the fluctuation term.")
    unload_weight: float = param(4.0, ge=0.0, le=100.0, doc="Weight of the unloading term.")
    unload_lag_samples: int = param(3, ge=1, le=50, doc="Unloading compared over this lag.")
    floor_counts: float = param(
        4.0, unit="counts", gt=0.0, le=1000.0, doc="Added to the load before normalising."
    )
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="Fingers whose sensors are used."
    )
    use_distal: bool = param(False, doc="Use the (unreliable) distal sensors too.")

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class MotionGateConfig:
    """The learned motor detector's gate while the arm moves (the robot's own state): a
    call then needs the evidence to exceed the threshold by what the arm's motion can
    explain, a margin plus a share of the arm's recent acceleration."""

    margin: float = param(
        0.0, ge=0.0, le=100.0, doc="Added to the threshold while the arm moves (log-odds)."
    )
    acc_gain: float = param(
        0.0,
        unit="1/(m/s^2)",
        ge=0.0,
        le=100.0,
        doc="Added to the threshold while the arm moves, per m/s^2 of the largest arm "
        "acceleration over the last window_s.",
    )
    window_s: float = param(
        0.1, unit="s", ge=0.0, le=2.0, doc="The window of the arm-acceleration envelope."
    )
    extra_confirm_samples: int = param(
        0, ge=0, le=50, doc="Confirming samples added while the arm moves."
    )

    def __post_init__(self) -> None:
        validate(self)


class SlipDetector(abc.ABC):
    """The common interface: ``reset()``, ``update(...) -> bool``, ``score``."""

    name: str = "detector"
    threshold: float = 0.0
    #: consecutive samples the evidence must stay high: the score is the minimum of the
    #: raw evidence over that many samples (1 = the raw evidence, the paper's rule)
    confirm_samples: int = 1

    def __init__(self) -> None:
        self.score = 0.0
        self._recent: collections.deque = collections.deque(maxlen=self.confirm_samples)

    def observe_context(self, motor_position_rad, arm_moving: bool, arm_position_m=None) -> None:
        """What the hand and arm report besides pressures and loads, before :meth:`update`
        (the motor positions, whether the arm moves, the arm's hand position); detectors
        that use it keep it (the base detector ignores it)."""
        return None

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget the history (a new grasp)."""

    @abc.abstractmethod
    def _score(
        self, pressure: np.ndarray, motor_load_n: np.ndarray | None, tightening: bool
    ) -> float:
        """The continuous slip evidence for this sample."""

    def update(
        self,
        pressure: np.ndarray,
        motor_load_n: np.ndarray | None = None,
        tightening: bool = False,
    ) -> bool:
        """One sample: True while slip is detected."""
        raw = float(self._score(np.asarray(pressure, dtype=float), motor_load_n, tightening))
        if self._recent.maxlen != self.confirm_samples:
            self._recent = collections.deque(self._recent, maxlen=self.confirm_samples)
        self._recent.append(raw)
        self.score = min(self._recent) if len(self._recent) == self.confirm_samples else 0.0
        return self.score > self.threshold

    def scores(
        self,
        pressures: np.ndarray,
        loads: np.ndarray | None = None,
        tightening=None,
        motor_positions: np.ndarray | None = None,
        moving=None,
        arm_positions: np.ndarray | None = None,
    ) -> np.ndarray:
        """Offline: the score of every sample of a recorded trace (for ROC curves)."""
        self.reset()
        out = np.empty(len(pressures))
        for t in range(len(pressures)):
            load = None if loads is None else loads[t]
            tight = False if tightening is None else bool(tightening[t])
            position = None if motor_positions is None else motor_positions[t]
            arm = None if arm_positions is None else arm_positions[t]
            self.observe_context(position, False if moving is None else bool(moving[t]), arm)
            self.update(pressures[t], load, tight)
            out[t] = self.score
        return out


class ThresholdDetector(SlipDetector):
    name = "threshold"

    def __init__(self, config: ThresholdConfig | None = None) -> None:
        super().__init__()
        self.config = config or ThresholdConfig()
        self.threshold = self.config.threshold_counts
        self.reset()

    def reset(self) -> None:
        self._hist: collections.deque = collections.deque(maxlen=self.config.lag_samples + 1)
        self._recent.clear()
        self.score = 0.0

    def _score(self, pressure, motor_load_n, tightening) -> float:
        cfg = self.config
        p = pressure[list(cfg.fingers), _sensor_slice(cfg.use_distal)]
        self._hist.append(p)
        if len(self._hist) <= cfg.lag_samples:
            return 0.0
        return float(np.max(np.abs(p - self._hist[0])))


class FFTDetector(SlipDetector):
    name = "fft"

    def __init__(self, config: FFTConfig | None = None) -> None:
        super().__init__()
        self.config = config or FFTConfig()
        self.threshold = self.config.threshold
        n = self.config.window_samples
        freqs = np.fft.rfftfreq(n, 1.0 / self.config.sample_rate_hz)
        lo, hi = self.config.band_hz
        self._band = (freqs >= lo) & (freqs <= hi)
        self._taper = np.hanning(n)
        self._norm = 1.0 / float(np.sum(self._taper**2))
        self.reset()

    def reset(self) -> None:
        self._hist: collections.deque = collections.deque(maxlen=self.config.window_samples)
        self._recent.clear()
        self.score = 0.0

    def _score(self, pressure, motor_load_n, tightening) -> float:
        cfg = self.config
        self._hist.append(pressure[list(cfg.fingers), _sensor_slice(cfg.use_distal)].ravel())
        if len(self._hist) < cfg.window_samples:
            return 0.0
        x = np.asarray(self._hist)  # (window, sensors)
        x = x - x.mean(axis=0)
        spec = np.fft.rfft(x * self._taper[:, None], axis=0)
        power = (np.abs(spec[self._band]) ** 2).sum(axis=0) * self._norm
        return float(power.max())


class PatternFeatures:
    """Per-sample features over all used sensors of the grasping fingers.

    ``shape``: L1 change of the pressure pattern after removing a uniform scaling (the grip
    tightening or relaxing scales the pattern; a slip moves or reshapes it), ``jerk``: L1
    second difference (fast fluctuation, stick-slip vibration), both divided by
    sqrt(load + floor) (the fluctuation of sliding rubber grows with the load);
    ``unload``: relative drop of each finger's total over the lag.
    """

    NAMES = ("shape", "jerk", "unload")

    def __init__(self, fingers, use_distal: bool, unload_lag: int, floor: float) -> None:
        self.fingers, self.sensors = list(fingers), _sensor_slice(use_distal)
        self.unload_lag, self.floor = unload_lag, floor
        self.reset()

    def reset(self) -> None:
        self._hist: collections.deque = collections.deque(maxlen=max(3, self.unload_lag + 1))

    def update(self, pressure: np.ndarray) -> np.ndarray:
        p = pressure[self.fingers, self.sensors]
        self._hist.append(p)
        h = self._hist
        if len(h) < 3:
            return np.zeros(3)
        p1, p2 = h[-2], h[-3]
        s0, s1 = p.sum(axis=1), p1.sum(axis=1)
        scale = np.where(s1 > 0, s0 / np.maximum(s1, 1e-9), 1.0)
        norm = np.sqrt(s0 + self.floor)
        shape = float((np.abs(p - scale[:, None] * p1).sum(axis=1) / norm).sum())
        jerk = float((np.abs(p - 2 * p1 + p2).sum(axis=1) / norm).sum())
        unload = 0.0
        if len(h) > self.unload_lag:
            s_old = h[-1 - self.unload_lag].sum(axis=1)
            unload = float((np.maximum(0.0, s_old - s0) / (s_old + self.floor)).sum())
        return np.array([shape, jerk, unload])


class PatternDetector(SlipDetector):
    name = "pattern"
    confirm_samples = 2

    def __init__(self, config: PatternConfig | None = None) -> None:
        super().__init__()
        self.config = config or PatternConfig()
        self.threshold = self.config.threshold
        c = self.config
        self._features = PatternFeatures(
            c.fingers, c.use_distal, c.unload_lag_samples, c.floor_counts
        )
        self.reset()

    def reset(self) -> None:
        self._features.reset()
        self._window: collections.deque = collections.deque(maxlen=self.config.window_samples)
        self._recent.clear()
        self.score = 0.0

    def _score(self, pressure, motor_load_n, tightening) -> float:
        c = self.config
        shape, jerk, unload = self._features.update(pressure)
        self._window.append(shape + c.jerk_weight * jerk)
        return float(np.mean(self._window)) + c.unload_weight * unload


# ---------------------------------------------------------------------- learned
_KIND = "slipkit.logistic_slip_detector"


@dataclass
class LogisticModel:
    """A logistic slip classifier, optionally on one tanh hidden layer (a small MLP);
    numpy runtime, JSON artefact."""

    mean: np.ndarray
    std: np.ndarray
    weights: np.ndarray
    bias: float
    threshold: float = 0.0
    history: int = 4
    feature_names: tuple[str, ...] = ()
    hidden_weights: np.ndarray | None = None
    hidden_bias: np.ndarray | None = None
    #: the inputs: ``pressure`` (barometers only) or ``motor`` (plus motor channels, arm)
    feature_set: str = "pressure"

    def logit(self, x: np.ndarray) -> np.ndarray:
        """The score (log-odds of slip); the detector thresholds this."""
        z = (x - self.mean) / self.std
        if self.hidden_weights is not None:
            z = np.tanh(z @ self.hidden_weights + self.hidden_bias)
        return z @ self.weights + self.bias

    def probability(self, x: np.ndarray) -> np.ndarray:
        return 1.0 / (1.0 + np.exp(-np.clip(self.logit(x), -50, 50)))

    def to_dict(self) -> dict:
        """The JSON-ready artefact (the format of :meth:`to_json`)."""
        data = {
            "kind": _KIND,
            "mean": self.mean.tolist(),
            "std": self.std.tolist(),
            "weights": self.weights.tolist(),
            "bias": self.bias,
            "threshold": self.threshold,
            "history": self.history,
            "feature_names": list(self.feature_names),
            "feature_set": self.feature_set,
        }
        if self.hidden_weights is not None:
            data["hidden_weights"] = self.hidden_weights.tolist()
            data["hidden_bias"] = self.hidden_bias.tolist()
        return data

    def to_json(self, path: str | Path) -> Path:
        return write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")  # atomic

    @classmethod
    def from_dict(cls, data: dict, where: str = "the model") -> LogisticModel:
        """The model of a :meth:`to_dict` mapping; refuses one whose sizes do not match."""
        if data.get("kind") != _KIND:
            raise ConfigError(f"{where} is not a slipkit logistic slip detector")
        n = len(data["mean"])
        hidden = data.get("hidden_weights")
        n_out = len(hidden[0]) if hidden else n
        fset = data.get("feature_set", "pressure")
        if fset not in FEATURE_SETS:
            raise ConfigError(f"{where}: feature_set {fset!r} is not one of {FEATURE_SETS}")
        expected = _n_learned_features(data["history"], fset)
        if (
            len(data["std"]) != n
            or n != expected
            or len(data["weights"]) != n_out
            or (hidden is not None and (len(hidden) != n or len(data["hidden_bias"]) != n_out))
        ):
            raise ConfigError(
                f"{where}: the weights do not match history = {data['history']} "
                f"({expected} inputs of feature set {fset})"
            )
        return cls(
            np.asarray(data["mean"]),
            np.asarray(data["std"]),
            np.asarray(data["weights"]),
            float(data["bias"]),
            float(data["threshold"]),
            int(data["history"]),
            tuple(data["feature_names"]),
            None if hidden is None else np.asarray(hidden),
            None if hidden is None else np.asarray(data["hidden_bias"]),
            fset,
        )

    @classmethod
    def from_json(cls, path: str | Path) -> LogisticModel:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        return cls.from_dict(data, f"file {Path(path).name!r}")


_PER_FINGER = ("shape", "jerk", "load_rate_1", "load_rate_3", "centroid_shift")
#: the motor feature set's additions: per grasping finger, then the arm
_MOTOR = ("motor_load_rate_1", "motor_load_rate_3", "log_motor_load", "motor_step_crad")
#: the arm's own motion (its replayed hand position): acceleration (world x, y, z and its
#: size, in units of 10 m/s^2) and the change of the acceleration over 3 samples
_ARM = ("arm_acc_x", "arm_acc_y", "arm_acc_z", "arm_acc", "arm_jerk", "arm_moving")
#: the long set's additions, per grasping finger: the net travel over the last 100 ms of the
#: pressure centroid (sensor pitches), of the finger's relative load and of its motor
#: (centi-radians): a slip moves on, a wobble in the hand comes back
_LONG = ("centroid_travel", "load_travel", "motor_travel")
_LONG_SAMPLES = 25
FEATURE_SETS = ("pressure", "motor", "motor-long")


def _uses_motor(feature_set: str) -> bool:
    return feature_set in ("motor", "motor-long")


def _n_learned_features(history: int, feature_set: str = "pressure") -> int:
    extra = 2 * len(_MOTOR) + len(_ARM) if _uses_motor(feature_set) else 0
    extra += 2 * len(_LONG) if feature_set == "motor-long" else 0
    return 2 * len(_PER_FINGER) * history + 3 + extra


def learned_feature_names(history: int, feature_set: str = "pressure") -> tuple[str, ...]:
    names = [f"{n}.f{f}[t-{k}]" for k in range(history) for f in (0, 1) for n in _PER_FINGER]
    names += ["log_load", "max_abs_diff", "tightening"]
    if _uses_motor(feature_set):
        names += [f"{n}.f{f}" for f in (0, 1) for n in _MOTOR] + list(_ARM)
    if feature_set == "motor-long":
        names += [f"{n}.f{f}" for f in (0, 1) for n in _LONG]
    return tuple(names)


class LearnedFeatures:
    """The learned detector's input: for each of the two grasping fingers and each of the
    last ``history`` samples, the pattern's shape change and fluctuation (as in
    :class:`PatternFeatures`, per finger), the relative load change over 1 and 3 samples
    (signed) and the shift of the pressure centroid along the row (in sensor pitches);
    plus the log of the total load, the largest single-sensor change and the controller's
    tightening flag."""

    def __init__(
        self,
        history: int = 4,
        fingers=GRASP_FINGERS,
        use_distal: bool = False,
        feature_set: str = "pressure",
    ) -> None:
        self.history = history
        self.fingers, self.sensors = list(fingers), _sensor_slice(use_distal)
        self.floor = 4.0
        self.dt_s = CONTROL_DT_S
        self.feature_set = feature_set
        self.reset()

    def reset(self) -> None:
        n = 2 * len(_PER_FINGER)
        self._win: collections.deque = collections.deque(
            [np.zeros(n)] * self.history, maxlen=self.history
        )
        self._hist: collections.deque = collections.deque(maxlen=4)
        self._loads: collections.deque = collections.deque(maxlen=4)
        self._positions: collections.deque = collections.deque(maxlen=2)
        self._arm: collections.deque = collections.deque(maxlen=3)
        self._acc: collections.deque = collections.deque(maxlen=4)
        self._long: collections.deque = collections.deque(maxlen=_LONG_SAMPLES + 1)
        #: the size of the arm's latest acceleration, m/s^2 (the motion gate reads it)
        self.arm_acc_m_s2 = 0.0

    def arm_features(self, arm_position_m, moving: bool) -> np.ndarray:
        """The arm's acceleration (world x, y, z, size; units of 10 m/s^2, from the second
        difference of its hand positions over the control period), the size of its change
        over 3 samples, and the arm-moving flag: what lets the detector tell an inertial
        load from a slip. A missing position counts as still."""
        pos = (
            np.zeros(3)
            if arm_position_m is None
            else np.nan_to_num(np.asarray(arm_position_m, float))
        )
        self._arm.append(pos)
        acc = np.zeros(3)
        if len(self._arm) == 3:
            a = self._arm
            acc = (a[2] - 2.0 * a[1] + a[0]) / (self.dt_s**2 * 10.0)
        self._acc.append(acc)
        self.arm_acc_m_s2 = 10.0 * float(np.linalg.norm(acc))
        jerk = float(np.linalg.norm(acc - self._acc[0]))
        return np.array([*acc, float(np.linalg.norm(acc)), jerk, 1.0 if moving else 0.0])

    def motor_features(
        self, motor_load_n, motor_position_rad, moving: bool, arm_position_m=None
    ) -> np.ndarray:
        """The motor set's additions: per grasping finger the motor load's relative change
        over 1 and 3 samples, its log level and the motor's step (centi-radians); then the
        arm's motion (:meth:`arm_features`). Missing readings count as unchanged."""
        f = self.fingers
        load = np.zeros(len(f)) if motor_load_n is None else np.asarray(motor_load_n, float)[f]
        load = np.nan_to_num(np.maximum(load, 0.0))
        self._loads.append(load)
        pos = None if motor_position_rad is None else np.asarray(motor_position_rad, float)[f]
        self._positions.append(np.zeros(len(f)) if pos is None else np.nan_to_num(pos))
        old1, old3 = self._loads[-2 if len(self._loads) > 1 else -1], self._loads[0]
        step = self._positions[-1] - self._positions[0]
        per = np.column_stack(
            [(load - old1) / (old1 + 1.0), (load - old3) / (old3 + 1.0), np.log1p(load), 100 * step]
        )
        return np.concatenate([per.ravel(), self.arm_features(arm_position_m, moving)])

    def update(
        self,
        pressure: np.ndarray,
        tightening: bool,
        motor_load_n=None,
        motor_position_rad=None,
        moving: bool = False,
        arm_position_m=None,
    ) -> np.ndarray:
        p = np.asarray(pressure, float)[self.fingers, self.sensors]
        self._hist.append(p)
        h = self._hist
        base = np.zeros((2, len(_PER_FINGER)))
        diff = 0.0
        if len(h) >= 3:
            p1, p2 = h[-2], h[-3]
            s0, s1 = p.sum(axis=1), p1.sum(axis=1)
            scale = np.where(s1 > 0, s0 / np.maximum(s1, 1e-9), 1.0)
            norm = np.sqrt(s0 + self.floor)
            base[:, 0] = np.abs(p - scale[:, None] * p1).sum(axis=1) / norm
            base[:, 1] = np.abs(p - 2 * p1 + p2).sum(axis=1) / norm
            base[:, 2] = (s0 - s1) / (s1 + self.floor)
            s3 = h[0].sum(axis=1)
            base[:, 3] = (s0 - s3) / (s3 + self.floor)
            idx = np.arange(p.shape[1])
            c0 = (p @ idx) / (s0 + self.floor)
            c1 = (p1 @ idx) / (s1 + self.floor)
            base[:, 4] = c0 - c1
            diff = float(np.abs(p - p1).max())
        self._win.appendleft(base.ravel())
        ctx = [math.log1p(float(p.sum())), diff, 1.0 if tightening else 0.0]
        out = [np.concatenate(list(self._win)), ctx]
        if _uses_motor(self.feature_set):
            out.append(
                self.motor_features(motor_load_n, motor_position_rad, moving, arm_position_m)
            )
        if self.feature_set == "motor-long":
            out.append(self.long_features(p, motor_position_rad))
        return np.concatenate(out)

    def long_features(self, p: np.ndarray, motor_position_rad) -> np.ndarray:
        """Per grasping finger, over the last 100 ms (fewer samples at the start): the net
        travel of the pressure centroid (sensor pitches), the relative change of the
        finger's load, and the motor's travel (centi-radians); missing positions as still."""
        s0 = p.sum(axis=1)
        centroid = (p @ np.arange(p.shape[1])) / (s0 + self.floor)
        pos = np.zeros(len(self.fingers))
        if motor_position_rad is not None:
            pos = np.nan_to_num(np.asarray(motor_position_rad, float)[self.fingers])
        self._long.append((centroid, s0, pos))
        c_old, s_old, pos_old = self._long[0]
        return np.column_stack(
            [centroid - c_old, (s0 - s_old) / (s_old + self.floor), 100 * (pos - pos_old)]
        ).ravel()


class LearnedDetector(SlipDetector):
    """A learned model's log-odds of slip, confirmed over ``confirm_samples``; the motor
    set's detector also gates its calls while the arm moves (:class:`MotionGateConfig`)."""

    name = "learned"
    confirm_samples = 3

    def __init__(self, model: LogisticModel, gate: MotionGateConfig | None = None) -> None:
        super().__init__()
        self.model = model
        self.threshold = model.threshold
        self.gate = gate or MotionGateConfig()
        self._features = LearnedFeatures(model.history, feature_set=model.feature_set)
        self._context: tuple = (None, False, None)
        self.reset()

    def reset(self) -> None:
        self._features.reset()
        self._recent.clear()
        self.score = 0.0
        self._context = (None, False, None)
        n = max(1, int(round(self.gate.window_s / CONTROL_DT_S)))
        self._env: collections.deque = collections.deque(maxlen=n)
        self._raw: collections.deque = collections.deque(
            maxlen=self.confirm_samples + self.gate.extra_confirm_samples
        )

    def observe_context(self, motor_position_rad, arm_moving: bool, arm_position_m=None) -> None:
        self._context = (motor_position_rad, bool(arm_moving), arm_position_m)

    def _score(self, pressure, motor_load_n, tightening) -> float:
        position, moving, arm = self._context
        x = self._features.update(pressure, tightening, motor_load_n, position, moving, arm)
        return float(self.model.logit(x[None, :])[0])

    def motion_gate(self) -> float:
        """What the threshold is raised by now (0 with the arm still, or without the motor
        feature set, which has no arm channels)."""
        g = self.gate
        if not self._context[1] or not _uses_motor(self.model.feature_set):
            return 0.0
        return g.margin + g.acc_gain * (max(self._env) if self._env else 0.0)

    def update(self, pressure, motor_load_n=None, tightening: bool = False) -> bool:
        """One sample: the score (the raw evidence's minimum over ``confirm_samples``) above
        the threshold, and while the arm moves above the raised threshold for
        ``confirm_samples`` + ``extra_confirm_samples`` samples."""
        called = super().update(pressure, motor_load_n, tightening)
        self._env.append(self._features.arm_acc_m_s2)
        self._raw.append(self._recent[-1])
        if self._context[1] and _uses_motor(self.model.feature_set):
            n = self.confirm_samples + self.gate.extra_confirm_samples
            recent = list(self._raw)[-n:]
            called = len(recent) == n and min(recent) > self.threshold + self.motion_gate()
        return called


#: The hand-made detectors, by name, and the learned ones (a trained model each): the one
#: place the detectors' names live.
DETECTORS: dict[str, type[SlipDetector]] = {
    c.name: c for c in (ThresholdDetector, FFTDetector, PatternDetector)
}
LEARNED_DETECTORS: tuple[str, ...] = ("learned", "mlp", "mlp-motor")
DETECTOR_NAMES: tuple[str, ...] = (*DETECTORS, *LEARNED_DETECTORS)


def make_detector(
    name: str,
    config=None,
    model: LogisticModel | None = None,
    threshold: float | None = None,
) -> SlipDetector:
    """A detector by name (one of :data:`DETECTOR_NAMES`); a learned one needs its model.
    ``threshold`` (e.g. a calibrated one) replaces the config's or the model's."""
    if name in DETECTORS:
        det = DETECTORS[name](config)
    elif name in LEARNED_DETECTORS:
        if model is None:
            raise ConfigError(f"detector {name!r} needs a trained model (slipkit.hand.learn)")
        det = LearnedDetector(model, config if isinstance(config, MotionGateConfig) else None)
        det.name = name
    else:
        raise ConfigError(f"detector {name!r} is not known; allowed: {', '.join(DETECTOR_NAMES)}")
    if threshold is not None:
        det.threshold = float(threshold)
    return det
