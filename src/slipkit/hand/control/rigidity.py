"""Rigid or deformable (paper 001, section III.B), and a stiffness estimate that fixes it.

The paper's protocol, exactly (:class:`RigidityProbe` runs it, :class:`PaperRigidityClassifier`
decides):

1. close until touch (any proximal sensor > 1.0), record each finger's motor load;
2. raise the pressure threshold to 50.0;
3. close until it is reached, record the loads again;
4. if the change of the load exceeds a threshold the object is deformable, else rigid.

"This method is effectively monitoring how much work the motors have to do to produce a
pressure value of 50.0." It fails on sharp-edged rigid objects: the fingers do not wrap
them at first contact, keep curling when the threshold is raised, and the load rises as
for a soft object. The threshold "was calculated by trial-and-error";
:func:`calibrate_threshold` chooses it from labelled grasps instead.

:class:`StiffnessEstimator` uses the same grasp: during step 3 it relates the force each
proximal link presses with (from the motor load, the tendon's moment arm, the proximal
return spring and the contact's place on the link, which the pressure row tells) to the
object's compression (the two proximal links' closing at their contact points, from the
proximal joint encoders). The slope is the object's compliance between the fingers; a
sharp-edged rigid object blocks the proximal links while the distal links curl, so its
compliance stays near zero however far the motors turn. Only samples before the distal
links start to curl (tendon torque below the distal spring's preload) are used, where the
proximal force balance holds. Summing the two fingers' closing cancels a sideways shift
of the object. Where the two fingers' force rises part (one finger stops, the other
pushes on and turns the object against the palm: a shallow grasp of a brick), the samples
are left out. A squeeze whose estimate is undecided or has a large standard error (a
short squeeze: few samples over a narrow force range) is repeated, slower, and the two
estimates are weighted by their inverse variance. Pure numpy, importable without MuJoCo:
it runs on a real hand with proximal encoders (the Reflex hand has them) unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.control import Action
from slipkit.hand.control.events import ProbeDone
from slipkit.hand.control.touch import StallWatch, TouchConfig
from slipkit.hand.interface import (
    CONTROL_DT_S,
    GRASP_FINGERS,
    N_FINGERS,
    N_PROXIMAL,
    HandCommand,
    HandObservation,
)

__all__ = [
    "RigidityProbeConfig",
    "RigidityProbe",
    "ProbeDiagnostics",
    "GraspRecord",
    "PaperRigidityClassifier",
    "FingerModel",
    "StiffnessEstimator",
    "StiffnessClassifier",
    "calibrate_threshold",
]


@dataclass(frozen=True)
class RigidityProbeConfig:
    """The paper's classification grasp."""

    touch_threshold: float = param(
        1.0, unit="counts", ge=0.0, le=1000.0, doc="Touch: a proximal sensor above this."
    )
    firm_threshold: float = param(
        50.0, unit="counts", ge=1.0, le=1000.0, doc="The raised threshold (paper: 50.0)."
    )
    touch_speed_rad_s: float = param(
        5.0, unit="rad/s", gt=0.0, le=50.0, doc="Motor speed while closing to touch."
    )
    squeeze_speed_rad_s: float = param(
        2.0, unit="rad/s", gt=0.0, le=50.0, doc="Motor speed while closing to the raised threshold."
    )
    settle_s: float = param(
        0.1, unit="s", ge=0.0, le=2.0, doc="Hold still before each load reading."
    )
    max_motor_rad: float = param(
        6.0,
        unit="rad",
        gt=0.0,
        le=10.0,
        doc="A finger that reaches this without the raised threshold stops there (the "
        "object gave way or the finger curled past it).",
    )
    fingers: tuple[int, ...] = param(
        GRASP_FINGERS, ge=0, le=N_FINGERS - 1, doc="The grasping fingers."
    )
    touch_fallback: bool = param(
        True,
        doc="Touch also on a blocked finger no sensor sees (motor load and encoder, "
        "slipkit.hand.control.touch); such a finger squeezes to firm_load_n.",
    )
    firm_load_n: float = param(
        30.0,
        unit="N",
        gt=0.0,
        le=1000.0,
        doc="The squeeze's end for a finger whose contact no sensor sees (below the load at "
        "which the distal link curls, 37.5 N here).",
    )
    second_squeeze_speed_rad_s: float = param(
        0.5,
        unit="rad/s",
        ge=0.0,
        le=50.0,
        doc="A grasp the estimate leaves undecided or uncertain (second_squeeze_stderr_mm_n) "
        "is squeezed again from touch at this slower speed (more samples over the same "
        "force range); 0 = never.",
    )
    second_squeeze_stderr_mm_n: float = param(
        0.06,
        unit="mm/N",
        gt=0.0,
        le=10.0,
        doc="Squeeze a second time when the first squeeze's compliance has a standard error "
        "above this (a short or narrow squeeze: the encoders' noise dominates it).",
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.firm_threshold <= self.touch_threshold:
            raise ConfigError(
                f"rigidity.firm_threshold = {self.firm_threshold:g} must exceed "
                f"touch_threshold = {self.touch_threshold:g}"
            )


@dataclass
class GraspRecord:
    """What one classification grasp recorded (hand sensors only)."""

    initial_load_n: np.ndarray | None = None
    final_load_n: np.ndarray | None = None
    initial_motor_rad: np.ndarray | None = None
    final_motor_rad: np.ndarray | None = None
    #: motor targets at touch (where a grip controller can start from after the probe)
    touch_targets_rad: np.ndarray | None = None
    touch_failed: bool = False
    firm_reached: dict[int, bool] = field(default_factory=dict)
    #: per grasping finger: the rule that saw its touch (pressure, or load: the fallback)
    touch_rules: dict[int, str] = field(default_factory=dict)
    #: the grasp was squeezed a second time (the first left the estimate undecided)
    second_squeeze: bool = False
    #: step 3 samples: (load (fingers,), proximal angle (fingers,), proximal pressures
    #: (fingers, N_PROXIMAL))
    squeeze: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    #: the first squeeze's samples when the grasp was squeezed a second time
    first_squeeze: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)

    @property
    def load_change_n(self) -> np.ndarray:
        if self.initial_load_n is None or self.final_load_n is None:
            raise ConfigError(
                "this grasp has no load readings (touch failed or the probe did not finish)"
            )
        return np.asarray(self.final_load_n, float) - np.asarray(self.initial_load_n, float)

    def arrays(self, first: bool = False) -> dict[str, np.ndarray]:
        """The squeeze samples as arrays: load (n, fingers), angle (n, fingers), pressure
        (n, fingers, N_PROXIMAL); ``first``: the first squeeze's of a re-squeezed grasp."""
        samples = self.first_squeeze if first else self.squeeze
        if not samples:
            return {
                "load": np.zeros((0, N_FINGERS)),
                "angle": np.zeros((0, N_FINGERS)),
                "pressure": np.zeros((0, N_FINGERS, N_PROXIMAL)),
            }
        load, angle, pres = zip(*samples, strict=True)
        return {
            "load": np.asarray(load, float),
            "angle": np.asarray(angle, float),
            "pressure": np.asarray(pres, float),
        }


@dataclass(frozen=True)
class ProbeDiagnostics:
    """The probe's phase and what the grasp recorded so far."""

    phase: str
    record: GraspRecord


class RigidityProbe:
    """Runs the paper's grasp: :meth:`step` per control period until the action carries
    :class:`~.events.ProbeDone`; the result is ``diagnostics().record``.

    Beyond the paper: touch falls back on the motor load and encoder where no sensor sees
    the contact (:class:`~.touch.StallWatch`; such a finger squeezes to ``firm_load_n``),
    and a grasp whose compliance ``estimator`` cannot estimate, or estimates with a
    standard error above ``second_squeeze_stderr_mm_n``, is released to its touch grip and
    squeezed again, slower (``second_squeeze_speed_rad_s``): the estimate then weighs both
    squeezes (:class:`StiffnessEstimator`); the paper's load change stays the first
    squeeze's."""

    name = "rigidity-probe"

    def __init__(
        self,
        config: RigidityProbeConfig | None = None,
        dt_s: float = CONTROL_DT_S,
        estimator: StiffnessEstimator | None = None,
    ) -> None:
        self.config = config or RigidityProbeConfig()
        self.dt_s = dt_s
        self.estimator = estimator
        self.reset()

    def reset(self) -> None:
        self._targets = np.zeros(N_FINGERS)
        self._record = GraspRecord()
        self._phase = "touch"
        self._reached = {k: False for k in self.config.fingers}
        self._wait = 0.0
        self._stall = StallWatch(TouchConfig(fallback=self.config.touch_fallback), self.dt_s)

    def step(self, obs: HandObservation) -> Action[HandCommand]:
        """One control period (steps 1-3 close, each followed by a settled load reading)."""
        if self._phase in ("touch", "squeeze", "squeeze2"):
            self._close(obs)
        elif self._phase.startswith("settle_") or self._phase == "release":
            self._settle(obs)
        events = (
            (ProbeDone(obs.time_s, self._record.touch_failed),) if self._phase == "done" else ()
        )
        return Action(HandCommand(motor_position_rad=tuple(self._targets)), events)

    def diagnostics(self) -> ProbeDiagnostics:
        return ProbeDiagnostics(self._phase, self._record)

    def _sample(self, obs: HandObservation, prox: np.ndarray) -> None:
        angle = obs.proximal_angle_rad
        if angle is None:
            angle = np.full(N_FINGERS, np.nan)
        self._record.squeeze.append(
            (
                np.asarray(obs.motor_load_n, float).copy(),
                np.asarray(angle, float).copy(),
                prox.astype(float).copy(),
            )
        )

    def _finger_reached(self, obs: HandObservation, prox: np.ndarray, k: int) -> bool:
        """Finger ``k`` has reached this closing's end (recording the touch rule)."""
        cfg, rec = self.config, self._record
        if self._phase == "touch":
            if float(np.max(prox[k])) > cfg.touch_threshold:
                rec.touch_rules[k] = "pressure"
            elif self._stall.blocked(obs, k):
                rec.touch_rules[k] = "load"
            return k in rec.touch_rules
        if rec.touch_rules.get(k) == "load":
            return float(np.asarray(obs.motor_load_n, float)[k]) >= cfg.firm_load_n
        return float(np.max(prox[k])) > cfg.firm_threshold

    def _close(self, obs: HandObservation) -> None:
        cfg, rec = self.config, self._record
        prox = np.asarray(obs.pressure)[:, :N_PROXIMAL]
        touch = self._phase == "touch"
        speed = {
            "touch": cfg.touch_speed_rad_s,
            "squeeze": cfg.squeeze_speed_rad_s,
            "squeeze2": cfg.second_squeeze_speed_rad_s,
        }[self._phase]
        self._stall.observe(obs)
        if not touch:
            self._sample(obs, prox)
        for k in cfg.fingers:
            if self._reached[k]:
                continue
            if self._finger_reached(obs, prox, k):
                self._reached[k] = True
            else:
                self._targets[k] = min(cfg.max_motor_rad, self._targets[k] + speed * self.dt_s)
                if self._targets[k] >= cfg.max_motor_rad:
                    self._reached[k] = True
                    if touch:
                        rec.touch_failed = True
                    else:
                        rec.firm_reached[k] = False
        if all(self._reached.values()):
            self._wait = 0.0
            self._phase = "settle_" + self._phase

    def _squeeze_again(self) -> bool:
        """The first squeeze left the estimate undecided or uncertain."""
        cfg = self.config
        if self.estimator is None or cfg.second_squeeze_speed_rad_s <= 0.0:
            return False
        est = self.estimator.estimate(self._record)
        if not math.isfinite(est.compliance_mm_n):
            return True
        return not est.stderr_mm_n <= cfg.second_squeeze_stderr_mm_n

    def _settle(self, obs: HandObservation) -> None:
        cfg, rec = self.config, self._record
        self._wait += self.dt_s
        if self._wait < cfg.settle_s * (3 if self._phase == "release" else 1) - 1e-12:
            return
        load = np.asarray(obs.motor_load_n, float).copy()
        motor = np.asarray(obs.motor_position_rad, float).copy()
        if self._phase == "settle_touch":
            rec.initial_load_n, rec.initial_motor_rad = load, motor
            rec.touch_targets_rad = self._targets.copy()
            self._phase = "done" if rec.touch_failed else "squeeze"
            self._reached = {k: False for k in cfg.fingers}
        elif self._phase == "settle_squeeze":
            rec.final_load_n, rec.final_motor_rad = load, motor
            for k in cfg.fingers:
                rec.firm_reached.setdefault(k, True)
            self._phase = "done"
            if self._squeeze_again():  # release to the touch grip, then squeeze again slower
                rec.second_squeeze = True
                self._targets = rec.touch_targets_rad.copy()
                self._wait, self._phase = 0.0, "release"
        elif self._phase == "release":
            rec.first_squeeze, rec.squeeze = rec.squeeze, []
            self._phase = "squeeze2"
            self._reached = {k: False for k in cfg.fingers}
        else:  # settle_squeeze2
            self._phase = "done"


def calibrate_threshold(
    values, deformable, log: bool = False, floor: float = 1e-3
) -> tuple[float, float]:
    """The threshold on ``values`` (deformable above it) with the best *balanced* accuracy
    (the mean of the rigid and the deformable recall, so a set with more deformable than
    rigid grasps cannot make "everything is deformable" the best rule) on the labelled
    grasps: midway between neighbouring sorted values (on a log scale with ``log``, values
    below ``floor`` taken as ``floor``: for quantities that span decades, like a
    compliance); ties go to the widest margin. Returns (threshold, balanced accuracy on the
    given grasps)."""
    v = np.asarray(values, float)
    y = np.asarray(deformable, bool)
    if v.size == 0 or v.size != y.size:
        raise ConfigError("calibration needs labelled grasps (values and labels of equal length)")
    if not np.all(np.isfinite(v)):
        raise ConfigError("calibration values must be finite")
    if log:
        v = np.log(np.maximum(v, floor))
    order = np.sort(np.unique(v))
    cands = np.concatenate([[order[0] - 1.0], (order[:-1] + order[1:]) / 2, [order[-1] + 1.0]])
    best, best_acc, best_margin = cands[0], -1.0, -1.0

    def balanced(called: np.ndarray) -> float:
        recalls = [
            float(np.mean(called[y == cls] == cls)) for cls in (False, True) if (y == cls).any()
        ]
        return float(np.mean(recalls))

    for c in cands:
        acc = balanced(v > c)
        margin = float(np.min(np.abs(v - c)))
        if acc > best_acc + 1e-12 or (abs(acc - best_acc) <= 1e-12 and margin > best_margin):
            best, best_acc, best_margin = float(c), acc, margin
    return (float(np.exp(best)) if log else best), best_acc


@dataclass
class PaperRigidityClassifier:
    """Deformable when the mean change of the grasping fingers' motor load exceeds
    ``threshold_n`` (the paper's rule; its threshold comes from :func:`calibrate_threshold`)."""

    threshold_n: float = 20.0
    fingers: tuple[int, ...] = GRASP_FINGERS
    name: str = "paper"

    def score(self, record: GraspRecord) -> float:
        return float(np.mean(record.load_change_n[list(self.fingers)]))

    def classify(self, record: GraspRecord) -> bool:
        """True = deformable."""
        return self.decide(self.score(record))

    def decide(self, score_n: float) -> bool:
        """The rule on an already computed load change."""
        return bool(score_n > self.threshold_n)


@dataclass(frozen=True)
class FingerModel:
    """The finger constants the estimator's force balance needs (hardware data sheet or a
    one-off calibration; the simulated hand's values by default)."""

    pulley_radius_mm: float = param(8.0, unit="mm", gt=0.0, le=50.0, doc="Tendon moment arm.")
    proximal_spring_nm_rad: float = param(
        0.05, unit="N m/rad", ge=0.0, le=5.0, doc="Proximal return spring."
    )
    distal_curl_torque_nm: float = param(
        0.3,
        unit="N m",
        ge=0.0,
        le=10.0,
        doc="Tendon torque at which the distal link starts to curl (distal spring x preload).",
    )
    sensor_x_mm: tuple[float, ...] = param(
        (9.0, 20.0, 31.0, 42.0, 53.0),
        unit="mm",
        ge=0.0,
        le=200.0,
        doc="Proximal sensor positions along the link from the joint.",
    )
    proximal_length_mm: float = param(
        62.0,
        unit="mm",
        gt=0.0,
        le=200.0,
        doc="Proximal link length: the contact lever of a finger whose contact no sensor "
        "sees (touched by the load fallback: the contact sits past the last sensor).",
    )

    def __post_init__(self) -> None:
        validate(self)
        if len(self.sensor_x_mm) != N_PROXIMAL:
            raise ConfigError(f"finger.sensor_x_mm needs {N_PROXIMAL} values")


@dataclass(frozen=True)
class StiffnessEstimate:
    compliance_mm_n: float
    stiffness_n_mm: float
    samples: int
    force_range_n: float
    #: the compliance's standard error from the fit's residuals (NaN: no estimate)
    stderr_mm_n: float = math.nan


#: below this mean force rise (N) since the squeeze's start the fingers' rises are not compared
_MIN_RISE_N = 0.5


def _nan_estimate(samples: int, span: float = 0.0) -> StiffnessEstimate:
    return StiffnessEstimate(math.nan, math.nan, samples, span)


def _combined(first: StiffnessEstimate, last: StiffnessEstimate) -> StiffnessEstimate:
    """Two squeezes' estimates weighted by their inverse variance (one where the other
    gives none)."""
    if not math.isfinite(first.compliance_mm_n):
        return last
    if not math.isfinite(last.compliance_mm_n):
        return first
    w = [1.0 / max(e.stderr_mm_n, 1e-9) ** 2 for e in (first, last)]
    c = (w[0] * first.compliance_mm_n + w[1] * last.compliance_mm_n) / (w[0] + w[1])
    return StiffnessEstimate(
        c,
        1.0 / c if c > 0.0 else math.inf,
        first.samples + last.samples,
        max(first.force_range_n, last.force_range_n),
        1.0 / math.sqrt(w[0] + w[1]),
    )


class StiffnessEstimator:
    """Object compliance between the fingers from one :class:`GraspRecord` (see module),
    with its standard error (from the fit's residuals); of a grasp squeezed twice, both
    squeezes' estimates weighted by their inverse variance.

    ``min_pressure``: a sample's least pressure sum on a seen link; ``unseen_pressure``: a
    pressure-touched finger whose median pressure sum stays below it is treated as one no
    sensor sees (lever: the link's length); ``max_imbalance``: samples where the two
    fingers' force rises since the squeeze's start differ by more than this share of their
    mean are left out (both contacts seen only)."""

    def __init__(
        self,
        finger: FingerModel | None = None,
        fingers: tuple[int, ...] = GRASP_FINGERS,
        curl_margin: float = 0.9,
        min_pressure: float = 3.0,
        unseen_pressure: float = 3.0,
        max_imbalance: float = 0.3,
    ) -> None:
        self.finger = finger or FingerModel()
        self.fingers = fingers
        self.curl_margin = curl_margin
        self.min_pressure = min_pressure
        self.unseen_pressure = unseen_pressure
        self.max_imbalance = max_imbalance

    def estimate(self, record: GraspRecord) -> StiffnessEstimate:
        last = self.fit(record.arrays(), record.touch_rules)
        if not record.first_squeeze:
            return last
        return _combined(self.fit(record.arrays(first=True), record.touch_rules), last)

    def fit(self, a: dict[str, np.ndarray], touch_rules: dict[int, str]) -> StiffnessEstimate:
        """One squeeze's estimate from its samples (:meth:`GraspRecord.arrays`)."""
        f = list(self.fingers)
        load, angle, pres = a["load"][:, f], a["angle"][:, f], a["pressure"][:, f]
        fm = self.finger
        r = fm.pulley_radius_mm * 1e-3
        if len(load) < 3:
            return _nan_estimate(len(load))
        if np.isnan(angle).all():
            raise ConfigError(
                "StiffnessEstimator needs proximal_angle_rad in the observations (proximal "
                "joint encoders); this grasp recorded none"
            )
        # where each link is pressed: the pressure-weighted sensor position
        xs = np.asarray(fm.sensor_x_mm, float)
        total = pres.sum(axis=2)
        along_mm = (pres * xs).sum(axis=2) / np.maximum(total, 1e-9)
        # a contact no sensor sees: touched by the load rule, or (a sensor's noise fired
        # the pressure rule) one whose pressure stays below unseen_pressure most of the squeeze
        unseen = np.array([touch_rules.get(k) == "load" for k in f])
        unseen |= np.median(total, axis=0) < self.unseen_pressure
        along_mm[:, unseen] = fm.proximal_length_mm
        ok = np.all((total >= self.min_pressure) | unseen[None, :], axis=1)
        ok &= np.all(load * r < self.curl_margin * fm.distal_curl_torque_nm, axis=1)
        if ok.sum() < 3:
            return _nan_estimate(int(ok.sum()))
        d_m = np.median(along_mm[ok], axis=0) * 1e-3  # contact lever per finger
        force = (load * r - fm.proximal_spring_nm_rad * angle) / d_m  # N per finger
        # a free object carries the same force to both fingers; where they part, something
        # else (the palm, the table) takes the difference and the closing is not compression
        # (compared as the rise since the first usable sample: an offset between the
        # fingers' forces, such as a return spring's torque the model misjudges, cancels)
        rise = force - force[int(np.argmax(ok))]
        mean_rise = np.abs(rise.mean(axis=1))
        spread = np.ptp(rise, axis=1) / np.maximum(mean_rise, 1e-9)
        parted = (spread > self.max_imbalance) & (mean_rise >= _MIN_RISE_N)
        if not unseen.any():  # an unseen contact's lever, hence its force scale, is a guess
            ok &= ~parted
        n = int(ok.sum())
        if n < 3:
            return _nan_estimate(n)
        force = force[ok]
        squeeze_n = force.mean(axis=1)
        closing_mm = (angle[ok] * d_m * 1e3).sum(axis=1)  # both links' travel at the contact
        span = float(squeeze_n.max() - squeeze_n.min())
        if span < 0.2:
            return _nan_estimate(n, span)
        # compliance = d(closing)/d(force); least squares of closing on force (force is the
        # cleaner signal, the encoder noise sits in the closing)
        fc = squeeze_n - squeeze_n.mean()
        cc = closing_mm - closing_mm.mean()
        sxx = float(np.sum(fc * fc))
        slope = float(np.sum(fc * cc) / sxx)
        resid = cc - slope * fc
        se = math.sqrt(float(np.sum(resid * resid)) / max(n - 2, 1) / sxx)
        stiffness = 1.0 / slope if slope > 0.0 else math.inf
        return StiffnessEstimate(slope, stiffness, n, span, se)


@dataclass
class StiffnessClassifier:
    """Deformable when the estimated compliance exceeds ``threshold_mm_n``."""

    threshold_mm_n: float = 0.05
    estimator: StiffnessEstimator = field(default_factory=StiffnessEstimator)
    name: str = "stiffness"

    def score(self, record: GraspRecord) -> float:
        """The compliance, mm/N; NaN when the grasp gave too little to estimate it."""
        return self.estimator.estimate(record).compliance_mm_n

    def classify(self, record: GraspRecord) -> bool | None:
        """True = deformable, False = rigid, None = undecided (too few usable samples:
        the caller decides what to do, e.g. grip as for a rigid object and probe again)."""
        return self.decide(self.score(record))

    def decide(self, compliance_mm_n: float | None) -> bool | None:
        """The rule on an already estimated compliance (None or NaN: undecided)."""
        c = compliance_mm_n
        return None if c is None or not math.isfinite(c) else bool(c > self.threshold_mm_n)
