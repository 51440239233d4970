"""One trial of the hold evaluation (paper 001): touch, then a fixed squeeze or a closed loop.

:class:`RecordingSpec` (a fixed squeeze) or :class:`ClosedLoopSpec` says what to run; :func:`run_trial` runs it through the episode
runner (:mod:`.episode`) and returns a :class:`HoldTrialResult`, whose :meth:`~HoldTrialResult.record`
is one line of ``trials.jsonl``. The closed loop is a
:class:`~slipkit.hand.control.hold.HoldController`; the *oracle* detector
(:class:`OracleHold`, a :class:`~.episode.TruthObserver`) is given the true slip label
by the episode runner, so it lives here and not among the controllers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from slipkit.core.config import ConfigError
from slipkit.core.control import Action
from slipkit.core.faults import FaultSpec
from slipkit.hand.control.events import SlipDetected, Tightened, Touched
from slipkit.hand.control.grip import PaperGripConfig, StabiliserConfig, make_grip
from slipkit.hand.control.hold import HoldController, HoldDiagnostics
from slipkit.hand.control.slip_detection import (
    LEARNED_DETECTORS,
    LogisticModel,
    MotionGateConfig,
    SlipDetector,
    make_detector,
)
from slipkit.hand.control.supervisor import HandGuardConfig, supervised
from slipkit.hand.control.touch import TouchCloser, TouchConfig
from slipkit.hand.experiments.episode import (
    Frame,
    HoldTargets,
    Phase,
    command,
    run_episode,
    start_episode,
    supervisor_faults,
)
from slipkit.hand.experiments.hold_metrics import HoldMetrics, trial_metrics
from slipkit.hand.interface import (
    GRASP_FINGERS,
    N_FINGERS,
    N_SENSORS,
    HandGroundTruth,
    HandObservation,
)
from slipkit.hand.movement import make_motion
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import DisturbanceConfig, HandWorld, HandWorldConfig

__all__ = [
    "HoldTrialSpec",
    "RecordingSpec",
    "ClosedLoopSpec",
    "HoldTrialResult",
    "OracleDetector",
    "OracleHold",
    "run_trial",
    "touch_rule_name",
    "ORACLE",
    "RAMPS",
]

ORACLE = "oracle"
_GRASP = list(GRASP_FINGERS)
_TOUCH_MAX_STEPS = 600
_TOUCH_SETTLE_STEPS = 25
_SQUEEZE_SETTLE_STEPS = 40
_TRACE_KEYS = ("det", "score", "label", "slip_mm", "speed", "grip", "moving", "pull", "tight")
#: the recording that tightens during the hold: +0.01 rad per period over this window, s
#: the recordings that change the grip during the movement, by name: (start s, end s,
#: motor step per period rad) windows. ``slow``: +2.5 rad/s while the arm holds still;
#: ``fast``: the closed loops' own rates, +6 rad/s then -0.5 rad/s (the stabiliser's relax)
#: ``pulses``: what a closed loop does while the arm moves, short +6 rad/s bursts (one to
#: four control periods' worth of alarms) and -0.5 rad/s relaxing, through the lift, the
#: carry or shake and the pulls
RAMPS = {
    "slow": ((1.2, 1.5, 0.01),),
    "fast": ((2.3, 2.45, 0.024), (2.6, 3.0, -0.002)),
    "pulses": (
        (0.45, 0.49, 0.024),
        (0.7, 0.72, 0.024),
        (1.3, 1.36, 0.024),
        (1.45, 1.75, -0.002),
        (1.9, 1.93, 0.024),
        (2.1, 2.14, 0.024),
        (2.3, 2.8, -0.002),
        (3.0, 3.04, 0.024),
        (3.3, 3.8, -0.002),
    ),
}


@dataclass(frozen=True)
class HoldTrialSpec:
    """What every hold trial shares: the object, the hand's orientation, the disturbance,
    the seed and the randomisation; :class:`RecordingSpec` and :class:`ClosedLoopSpec` say
    what runs after touch."""

    object: HandObjectSpec
    object_name: str
    roll: float
    disturbance: str
    seed: int
    split: str | None = None
    mass_spread: float = 0.0
    depth_jitter_mm: float = 0.0
    slip_vibration: float = 0.08
    pull_rate: float = 4.0
    record: bool = False
    #: the pull of a ``disturbance`` other than ``gravity`` (None: the world's default ramp)
    pull: DisturbanceConfig | None = None
    #: the arm's motion (:data:`slipkit.hand.movement.MOTIONS`) and a shake's parameters
    motion: str = "carry"
    shake_amplitude_mm: float = 15.0
    shake_hz: float = 3.0
    #: sensor and command faults injected into the world (the fault evaluation)
    injected_faults: tuple[FaultSpec, ...] = ()
    #: the safety supervisor around touch and the hold controller (None: none)
    supervisor: HandGuardConfig | None = HandGuardConfig()

    kind: ClassVar[str] = ""

    def _fields(self) -> dict[str, Any]:
        """The record's level, ramp, detector, grip and method (None where not used)."""
        raise NotImplementedError


@dataclass(frozen=True)
class RecordingSpec(HoldTrialSpec):
    """An open-loop recording at a fixed squeeze of ``level`` rad beyond touch; ``ramp``:
    the grip is tightened during the hold."""

    level: float = 0.0
    ramp: bool = False
    #: which grip change a ``ramp`` recording makes (:data:`RAMPS`)
    ramp_kind: str = "slow"

    kind: ClassVar[str] = "fixed"

    def _fields(self) -> dict[str, Any]:
        return {
            "level": self.level,
            "ramp": self.ramp,
            "detector": None,
            "grip": None,
            "method": None,
        }


@dataclass(frozen=True)
class ClosedLoopSpec(HoldTrialSpec):
    """A closed loop: ``detector`` (a name of ``DETECTOR_NAMES`` or ``oracle``) driving the
    grip rule ``grip``; ``threshold`` (None: the detector's own) and the trained ``model`` of
    a learned detector."""

    detector: str = ""
    grip: str = ""
    method: str = ""
    threshold: float | None = None
    model: LogisticModel | None = None
    #: the learned motor detector's gate while the arm moves (None: the default, off)
    gate: MotionGateConfig | None = None
    #: the grip rule's configuration (None: its defaults)
    grip_config: StabiliserConfig | PaperGripConfig | None = None

    kind: ClassVar[str] = "closed"

    def __post_init__(self) -> None:
        if not self.detector or not self.grip:
            raise ConfigError("a closed-loop trial needs a detector and a grip")

    def _fields(self) -> dict[str, Any]:
        return {
            "level": None,
            "ramp": None,
            "detector": self.detector,
            "grip": self.grip,
            "method": self.method,
        }


@dataclass
class HoldTrialResult:
    """What one trial measured; ``touch_failed`` trials carry the spec's part only."""

    spec: RecordingSpec | ClosedLoopSpec
    mass_kg: float
    grasp_depth_mm: float
    touch_failed: bool = False
    touch_time_s: float = math.nan
    touch_grip_n: float = math.nan
    contact_to_sensor_mm: float = math.nan
    #: per grasping finger that touched: the rule that saw it (pressure, load)
    touch_rules: dict[str, str] = field(default_factory=dict)
    metrics: HoldMetrics | None = None
    final_targets_rad: list[float] = field(default_factory=list)
    #: the safety supervisor's Fault reasons (touch and hold phases)
    faults: list[str] = field(default_factory=list)
    trace: dict[str, np.ndarray] | None = None

    def record(self) -> dict[str, Any]:
        """The ``trials.jsonl`` line (and the reports' row); ``trace`` only if recorded."""
        s = self.spec
        out: dict[str, Any] = {
            "kind": s.kind,
            "object_name": s.object_name,
            "shape": s.object.shape,
            "roll": s.roll,
            "disturbance": s.disturbance,
            "motion": s.motion,
            "seed": s.seed,
            **s._fields(),
            "split": s.split,
            "mass_kg": self.mass_kg,
            "grasp_depth_mm": self.grasp_depth_mm,
        }
        if self.faults:
            out["faults"] = list(self.faults)
        out["touch_rules"] = dict(self.touch_rules)
        out["touch_rule"] = touch_rule_name(self.touch_rules, self.touch_failed)
        if self.touch_failed:
            return {**out, "touch_failed": True}
        out["touch_time_s"] = self.touch_time_s
        out["touch_grip_n"] = self.touch_grip_n
        out["contact_to_sensor_mm"] = self.contact_to_sensor_mm
        if self.metrics is not None:
            out.update(dataclasses.asdict(self.metrics))
        out["final_targets_rad"] = self.final_targets_rad
        if self.trace is not None:
            out["trace"] = self.trace
        return out


class OracleDetector(SlipDetector):
    """The physics bound: the true slip label, no delay (evaluation only)."""

    name = ORACLE

    def __init__(self) -> None:
        super().__init__()
        self.threshold = 0.5
        self._slipping = False

    def reset(self) -> None:
        self._recent.clear()
        self.score = 0.0

    def observe(self, slipping: bool) -> None:
        """The true slip label of the state the next pressure reading shows."""
        self._slipping = bool(slipping)

    def _score(self, pressure, motor_load_n, tightening) -> float:
        return float(self._slipping)


class OracleHold(HoldController):
    """Evaluation only: the paper's hold loop driven by the true slip label. The episode
    runner passes the ground truth in through :meth:`observe_truth` (it is a
    :class:`~.episode.TruthObserver`)."""

    def __init__(self, grip, dt_s: float) -> None:
        self._oracle = OracleDetector()
        super().__init__(self._oracle, grip, dt_s)

    def observe_truth(self, truth: HandGroundTruth) -> None:
        self._oracle.observe(truth.slipping)


class _FixedSqueeze:
    """The recordings' open loop: keep the squeezed grip; with ``ramp`` tighten it by a
    fixed step per period during the ramp window (detectors meet a tightening)."""

    name = "fixed"

    def __init__(self, targets, ramp: bool, dt_s: float, kind: str = "slow") -> None:
        self._targets = np.asarray(targets, float).copy()
        self._windows = RAMPS[kind] if ramp else ()
        self._dt_s, self._k = dt_s, 0
        self._tightening = False

    def step(self, obs: HandObservation) -> Action:
        t = self._k * self._dt_s
        self._k += 1
        steps = [d for a, b, d in self._windows if a <= t < b]
        self._tightening = bool(steps)
        if not self._tightening:
            return Action(command(self._targets))
        self._targets[_GRASP] = np.maximum(self._targets[_GRASP] + steps[0], 0.0)
        return Action(command(self._targets), (Tightened(obs.time_s),))

    def diagnostics(self) -> HoldDiagnostics:
        targets = tuple(float(x) for x in self._targets)
        return HoldDiagnostics("none", self.name, 0.0, False, self._tightening, targets)


def _closed_loop(spec: ClosedLoopSpec, targets, dt: float) -> HoldController:
    """The trial's hold controller, started from the touch grip ``targets``."""
    grip = make_grip(spec.grip, spec.grip_config)
    if spec.detector == ORACLE:
        ctrl: HoldController = OracleHold(grip, dt)
    else:
        gate = spec.gate if spec.detector in LEARNED_DETECTORS else None
        detector = make_detector(spec.detector, gate, model=spec.model, threshold=spec.threshold)
        ctrl = HoldController(detector, grip, dt)
    ctrl.reset(targets)
    return ctrl


class _HoldTrace:
    """Collects a hold phase's frames: the trace of :data:`_TRACE_KEYS`, the pressures and
    the last motor targets."""

    def __init__(self, ctrl) -> None:
        self._ctrl = ctrl
        self.rows: dict[str, list] = {k: [] for k in _TRACE_KEYS}
        self.pressures: list[np.ndarray] = []
        self.channels: dict[str, list] = {
            "motor_load": [],
            "motor_position": [],
            "command": [],
            "arm_position": [],
        }
        self.last = None
        self.dropped = False

    def __call__(self, frame: Frame) -> None:
        obs, truth, action, rec = frame.obs, frame.truth, frame.action, self.rows
        self.pressures.append(obs.pressure)
        self.channels["motor_load"].append(np.asarray(obs.motor_load_n, np.float32))
        self.channels["motor_position"].append(np.asarray(obs.motor_position_rad, np.float32))
        self.channels["command"].append(np.asarray(action.command.motor_position_rad, np.float32))
        self.channels["arm_position"].append(np.asarray(obs.arm_position_m, float))
        rec["det"].append(action.has(SlipDetected))
        rec["tight"].append(action.has(Tightened))
        rec["score"].append(self._ctrl.diagnostics().score)
        self.last = action.command.motor_position_rad
        rec["label"].append(truth.slipping)
        rec["slip_mm"].append(truth.slip_mm)
        rec["speed"].append(truth.slip_speed_mm_s)
        rec["grip"].append(float(truth.grip_force_n[_GRASP].mean()))
        rec["moving"].append(obs.arm_moving)
        rec["pull"].append(truth.pull_n)
        after = truth if frame.next_truth is None else frame.next_truth
        self.dropped = bool(after.dropped)

    def arrays(self) -> tuple[dict[str, np.ndarray], np.ndarray]:
        rec = {k: np.asarray(v, dtype=float) for k, v in self.rows.items()}
        pressures = np.nan_to_num(np.asarray(self.pressures, dtype=float), nan=0.0)
        pressures = np.clip(pressures, -(2**15), 2**15 - 1).astype(np.int16)  # injected faults
        return rec, pressures.reshape(-1, N_FINGERS, N_SENSORS)


def touch_rule_name(rules: dict[str, str], failed: bool) -> str:
    """The touch of a grasp in one word: ``pressure`` (the paper's rule on every grasping
    finger), ``load`` (the fallback on every finger), ``mixed``, or ``failed``."""
    if failed:
        return "failed"
    kinds = set(rules.values())
    return kinds.pop() if len(kinds) == 1 else "mixed"


def _guarded(spec: HoldTrialSpec, ctrl):
    return ctrl if spec.supervisor is None else supervised(ctrl, spec.supervisor)


def _touch(world: HandWorld, obs, result: HoldTrialResult, dt: float, watch=None):
    """Close until touch and let the grip settle; the touch targets, or None (failed)."""
    closer = _guarded(result.spec, TouchCloser(TouchConfig(), dt))
    ep = run_episode(
        world,
        obs,
        [
            Phase(closer, _TOUCH_MAX_STEPS, on_frame=watch, needs_done=True),
            Phase(HoldTargets(), _TOUCH_SETTLE_STEPS, on_frame=watch),
        ],
    )
    result.faults += [f.reason for f in supervisor_faults(ep.phases[0].events)]
    result.touch_rules = {
        str(e.finger): e.rule for e in ep.phases[0].events if isinstance(e, Touched)
    }
    if not ep.completed:
        return None, obs
    result.touch_time_s = ep.phases[0].steps * dt
    truth = world.ground_truth()
    result.touch_grip_n = float(truth.grip_force_n[_GRASP].mean())
    to_sensor = truth.contact_to_sensor_mm[_GRASP]
    result.contact_to_sensor_mm = (
        float(np.nanmean(to_sensor)) if np.isfinite(to_sensor).any() else math.nan
    )
    return np.asarray(ep.command.motor_position_rad, float), ep.obs


def run_trial(spec: RecordingSpec | ClosedLoopSpec, watch=None) -> HoldTrialResult:
    """One trial (a module-level function, so any executor can run it); ``watch(world,
    frame)``, if given, sees every frame of every phase (videos)."""
    world = HandWorld(
        HandWorldConfig(
            slip_vibration=spec.slip_vibration,
            injected_faults=spec.injected_faults,
            disturbance=spec.pull or DisturbanceConfig(),
        )
    )
    shake = (
        {"amplitude_mm": spec.shake_amplitude_mm, "frequency_hz": spec.shake_hz}
        if spec.motion == "shake"
        else {}
    )
    movement = make_motion(spec.motion, spec.roll, **shake)
    obs, obj = start_episode(
        world,
        spec.object,
        spec.seed,
        object_seed=spec.seed + 7919,
        mass_spread=spec.mass_spread,
        depth_jitter_mm=spec.depth_jitter_mm,
        movement=movement,
        pull=spec.disturbance != "gravity",
    )
    dt = world.control_dt_s
    result = HoldTrialResult(spec, obj.mass_kg, obj.grasp_depth_mm)
    seen = None if watch is None else (lambda frame: watch(world, frame))
    targets, obs = _touch(world, obs, result, dt, seen)
    if targets is None:
        result.touch_failed = True
        return result
    phases = []
    if isinstance(spec, ClosedLoopSpec):
        ctrl = _closed_loop(spec, targets, dt)
    else:
        targets[_GRASP] += spec.level
        phases.append(Phase(HoldTargets(targets), _SQUEEZE_SETTLE_STEPS, on_frame=seen))
        ctrl = _FixedSqueeze(targets, bool(spec.ramp), dt, spec.ramp_kind)
    guarded = _guarded(spec, ctrl)
    trace = _HoldTrace(guarded)
    n = int(round((movement.duration_s + 0.2) / dt))
    both = trace if seen is None else (lambda frame: (trace(frame), seen(frame)))
    phases += [
        Phase(HoldTargets(targets), 1, start_movement=True, on_frame=seen),
        Phase(guarded, n, on_frame=both, stop_on_drop=True),
    ]
    ep = run_episode(world, obs, phases)
    result.faults += [f.reason for f in supervisor_faults(ep.phases[-1].events)]
    rec, pressures = trace.arrays()
    result.metrics = trial_metrics(rec, dt, trace.dropped, spec.pull_rate)
    result.final_targets_rad = np.asarray(trace.last, float)[_GRASP].tolist()
    if spec.record:  # the recording: the trace, the pressures, loads, positions, commands
        result.trace = {k: v.astype(np.float32) for k, v in rec.items()}
        result.trace["pressure"] = pressures
        result.trace.update({k: np.stack(v) for k, v in trace.channels.items()})
    return result
