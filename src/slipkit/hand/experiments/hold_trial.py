"""One trial of the hold evaluation (paper 001): touch, then a fixed squeeze or a closed loop.

:class:`HoldTrialSpec` says what to run; :func:`run_trial` runs it through the episode
runner (:mod:`.episode`) and returns a :class:`HoldTrialResult`, whose :meth:`~HoldTrialResult.record`
is one line of ``trials.jsonl``. The closed loop is a
:class:`~slipkit.hand.control.hold.HoldController`; the *oracle* detector
(:class:`OracleDetector`) is fed the true slip label by the runner, so it lives here and
not among the controllers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slipkit.core.control import Action
from slipkit.hand.control.events import SlipDetected, Tightened
from slipkit.hand.control.grip import make_grip
from slipkit.hand.control.hold import HoldController, HoldDiagnostics
from slipkit.hand.control.slip_detection import LogisticModel, SlipDetector, make_detector
from slipkit.hand.control.touch import TouchCloser, TouchConfig
from slipkit.hand.experiments.episode import command, drive, hold_targets, start_episode
from slipkit.hand.experiments.hold_metrics import trial_metrics
from slipkit.hand.interface import GRASP_FINGERS, N_FINGERS, N_SENSORS, HandObservation
from slipkit.hand.movement import lift_hold_carry
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorld, HandWorldConfig

__all__ = ["HoldTrialSpec", "HoldTrialResult", "OracleDetector", "run_trial", "ORACLE"]

ORACLE = "oracle"
_GRASP = list(GRASP_FINGERS)
_TOUCH_MAX_STEPS = 600
_TOUCH_SETTLE_STEPS = 25
_SQUEEZE_SETTLE_STEPS = 40
_TRACE_KEYS = ("det", "score", "label", "slip_mm", "speed", "grip", "moving", "pull", "tight")
#: the recording that tightens during the hold: +0.01 rad per period over this window, s
_RAMP_WINDOW_S = (1.2, 1.5)
_RAMP_STEP_RAD = 0.01


@dataclass(frozen=True)
class HoldTrialSpec:
    """One trial: a recording at a fixed squeeze (``kind="fixed"``) or a closed loop."""

    kind: str
    object: HandObjectSpec
    object_name: str
    roll: float
    disturbance: str
    seed: int
    level: float | None = None
    ramp: bool | None = None
    detector: str | None = None
    grip: str | None = None
    method: str | None = None
    split: str | None = None
    threshold: float = 0.5
    model: LogisticModel | None = None
    mass_spread: float = 0.0
    depth_jitter_mm: float = 0.0
    slip_vibration: float = 0.08
    pull_rate: float = 4.0
    record: bool = False


@dataclass
class HoldTrialResult:
    """What one trial measured; ``touch_failed`` trials carry the spec's part only."""

    spec: HoldTrialSpec
    mass_kg: float
    grasp_depth_mm: float
    touch_failed: bool = False
    touch_time_s: float = math.nan
    touch_grip_n: float = math.nan
    contact_to_sensor_mm: float = math.nan
    metrics: dict[str, Any] = field(default_factory=dict)
    final_targets_rad: list[float] = field(default_factory=list)
    trace: dict[str, np.ndarray] | None = None

    def record(self) -> dict[str, Any]:
        """The ``trials.jsonl`` line (and the reports' row); ``trace`` only if recorded."""
        s = self.spec
        out: dict[str, Any] = {
            "kind": s.kind,
            "object_name": s.object_name,
            "roll": s.roll,
            "disturbance": s.disturbance,
            "seed": s.seed,
            "level": s.level,
            "ramp": s.ramp,
            "detector": s.detector,
            "grip": s.grip,
            "method": s.method,
            "split": s.split,
            "mass_kg": self.mass_kg,
            "grasp_depth_mm": self.grasp_depth_mm,
        }
        if self.touch_failed:
            return {**out, "touch_failed": True}
        out["touch_time_s"] = self.touch_time_s
        out["touch_grip_n"] = self.touch_grip_n
        out["contact_to_sensor_mm"] = self.contact_to_sensor_mm
        out.update(self.metrics)
        out["final_targets_rad"] = self.final_targets_rad
        if self.trace is not None:
            out["trace"] = self.trace
        return out


class OracleDetector(SlipDetector):
    """The physics bound: the true slip label (set by the runner each period), no delay."""

    name = ORACLE

    def __init__(self) -> None:
        super().__init__()
        self.threshold = 0.5
        self.label = False

    def reset(self) -> None:
        self._recent.clear()
        self.score = 0.0

    def _score(self, pressure, motor_load_n, tightening) -> float:
        return float(self.label)


class _FixedSqueeze:
    """The recordings' open loop: keep the squeezed grip; with ``ramp`` tighten it by a
    fixed step per period during the ramp window (detectors meet a tightening)."""

    name = "fixed"

    def __init__(self, targets, ramp: bool, dt_s: float) -> None:
        self._targets = np.asarray(targets, float).copy()
        self._ramp, self._dt_s, self._k = ramp, dt_s, 0
        self._tightening = False

    def step(self, obs: HandObservation) -> Action:
        t = self._k * self._dt_s
        self._k += 1
        self._tightening = self._ramp and _RAMP_WINDOW_S[0] <= t < _RAMP_WINDOW_S[1]
        if not self._tightening:
            return Action(command(self._targets))
        self._targets[_GRASP] += _RAMP_STEP_RAD
        return Action(command(self._targets), (Tightened(obs.time_s),))

    def diagnostics(self) -> HoldDiagnostics:
        targets = tuple(float(x) for x in self._targets)
        return HoldDiagnostics("none", self.name, 0.0, False, self._tightening, targets)


def _closed_loop(spec: HoldTrialSpec, targets, dt: float):
    """The trial's controller and, for the oracle, the detector the runner feeds."""
    oracle = OracleDetector() if spec.detector == ORACLE else None
    if oracle is not None:
        detector: SlipDetector = oracle
    else:
        detector = make_detector(spec.detector, model=spec.model)
        detector.threshold = float(spec.threshold)
    ctrl = HoldController(detector, make_grip(spec.grip), dt)
    ctrl.reset(targets)
    return ctrl, oracle


def run_trial(spec: HoldTrialSpec) -> HoldTrialResult:
    """One trial (a module-level function, so any executor can run it)."""
    world = HandWorld(HandWorldConfig(slip_vibration=spec.slip_vibration))
    movement = lift_hold_carry(spec.roll)
    obs, obj = start_episode(
        world,
        spec.object,
        spec.seed,
        object_seed=spec.seed + 7919,
        mass_spread=spec.mass_spread,
        depth_jitter_mm=spec.depth_jitter_mm,
        movement=movement,
        pull=spec.disturbance == "pull",
    )
    dt = world.control_dt_s
    result = HoldTrialResult(spec, obj.mass_kg, obj.grasp_depth_mm)
    touch = drive(world, obs, TouchCloser(TouchConfig(), dt), _TOUCH_MAX_STEPS)
    if touch.done is None:
        result.touch_failed = True
        return result
    result.touch_time_s = touch.steps * dt
    targets = np.asarray(touch.command.motor_position_rad, float)
    hold_targets(world, targets, _TOUCH_SETTLE_STEPS)
    truth = world.ground_truth()
    result.touch_grip_n = float(truth.grip_force_n[_GRASP].mean())
    to_sensor = truth.contact_to_sensor_mm[_GRASP]
    result.contact_to_sensor_mm = (
        float(np.nanmean(to_sensor)) if np.isfinite(to_sensor).any() else math.nan
    )
    oracle = None
    if spec.kind == "closed":
        ctrl, oracle = _closed_loop(spec, targets, dt)
    else:
        targets[_GRASP] += spec.level
        hold_targets(world, targets, _SQUEEZE_SETTLE_STEPS)
        ctrl = _FixedSqueeze(targets, bool(spec.ramp), dt)
    obs = world.step(command(targets, play_movement=True))
    n = int(round((movement.duration_s + 0.2) / dt))
    rec, pressures, dropped, last = _hold_loop(world, obs, ctrl, oracle, n)
    result.metrics = trial_metrics(rec, dt, dropped, spec.pull_rate)
    result.final_targets_rad = np.asarray(last, float)[_GRASP].tolist()
    if spec.record:
        result.trace = {k: v.astype(np.float32) for k, v in rec.items()}
        result.trace["pressure"] = pressures
    return result


def _hold_loop(world: HandWorld, obs, ctrl, oracle: OracleDetector | None, n: int):
    """Play the movement with controller ``ctrl`` (the oracle, if any, fed the true slip):
    the trace, pressures, dropped, last motor targets."""
    truth = world.ground_truth()
    rec = {k: np.zeros(n) for k in _TRACE_KEYS}
    pressures = np.zeros((n, N_FINGERS, N_SENSORS), dtype=np.int16)
    length, last = n, None
    for t in range(n):
        pressures[t] = obs.pressure
        if oracle is not None:
            oracle.label = bool(truth.slipping)
        action = ctrl.step(obs)
        rec["det"][t] = action.has(SlipDetected)
        rec["tight"][t] = action.has(Tightened)
        rec["score"][t] = ctrl.diagnostics().score
        last = action.command.motor_position_rad
        rec["label"][t] = truth.slipping
        rec["slip_mm"][t] = truth.slip_mm
        rec["speed"][t] = truth.slip_speed_mm_s
        rec["grip"][t] = float(truth.grip_force_n[_GRASP].mean())
        rec["moving"][t] = obs.arm_moving
        rec["pull"][t] = truth.pull_n
        if truth.dropped:
            length = t + 1
            break
        obs = world.step(action.command)
        truth = world.ground_truth()
    return {k: v[:length] for k, v in rec.items()}, pressures[:length], truth.dropped, last
