"""One grasp of the rigidity evaluation (paper 001): the paper's classification grasp, then
optionally a hold at a motor load.

:class:`GraspSpec` says what to run; :func:`rigidity_trial` runs it through the episode
runner (:mod:`.episode`) and returns a :class:`GraspResult`, whose
:meth:`~GraspResult.record` is one line of ``trials.jsonl``. The probe
(:class:`~slipkit.hand.control.rigidity.RigidityProbe`) ends with a ``ProbeDone`` event;
the grip is a :class:`~slipkit.hand.control.grip.LoadGrip` (``fixed``, ``level``) or a
:class:`~slipkit.hand.control.grip.RigidityAwareGrip` (``class-aware``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slipkit.hand.control.events import Tightened
from slipkit.hand.control.grip import LoadGrip, LoadGripConfig, RigidityAwareGrip
from slipkit.hand.control.rigidity import (
    FingerModel,
    GraspRecord,
    PaperRigidityClassifier,
    RigidityProbe,
    RigidityProbeConfig,
    StiffnessClassifier,
    StiffnessEstimate,
    StiffnessEstimator,
)
from slipkit.hand.control.supervisor import supervised
from slipkit.hand.experiments.episode import Frame, HoldTargets, Phase, run_episode, start_episode
from slipkit.hand.interface import GRASP_FINGERS
from slipkit.hand.movement import lift_hold_carry
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorld, HandWorldConfig, proximal_sensor_x_mm

__all__ = ["GraspSpec", "GraspResult", "rigidity_trial", "finger_model", "CLASS_AWARE"]

CLASS_AWARE = RigidityAwareGrip.name
_GRASP = list(GRASP_FINGERS)
_PROBE_MAX_STEPS = 4000
#: releasing the probe's squeeze: at least, at most (s); done below this share of the load
_RELEASE_S = (0.3, 1.5)
_RELEASED_LOAD_SHARE = 0.5
_CLOSE_MAX_S = 4.0
_SETTLE_S = 0.2


@dataclass(frozen=True)
class GraspSpec:
    """One classification grasp; with ``grip`` also a hold through the movement."""

    split: str | None
    object: HandObjectSpec
    object_name: str
    seed: int
    roll: float = 0.0
    mass_spread: float = 0.0
    depth_jitter_mm: float = 0.0
    probe: RigidityProbeConfig = field(default_factory=RigidityProbeConfig)
    grip: str | None = None
    load_n: float | None = None
    method: str | None = None
    rigid_load_n: float | None = None
    deformable_load_n: float | None = None
    stiffness_threshold: float | None = None
    held_slip_mm: float = 5.0


@dataclass
class GraspResult:
    """What one grasp measured: the object, the probe's readings, the hold (if any)."""

    spec: GraspSpec
    object: dict[str, Any]
    probe: dict[str, Any] | None = None
    hold: dict[str, Any] = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        s = self.spec
        out: dict[str, Any] = {
            "split": s.split,
            "object_name": s.object_name,
            "seed": s.seed,
            "grip": s.grip,
            "load_n": s.load_n,
            "method": s.method,
            **self.object,
        }
        if self.probe is None:
            return {**out, "probe_failed": True}
        return {**out, "probe_failed": False, **self.probe, **self.hold}


def finger_model(world_cfg: HandWorldConfig) -> FingerModel:
    """The estimator's finger constants of the simulated hand."""
    f = world_cfg.finger
    return FingerModel(
        pulley_radius_mm=f.pulley_radius_mm,
        proximal_spring_nm_rad=f.proximal_spring_nm_rad,
        distal_curl_torque_nm=f.distal_spring_nm_rad * f.distal_preload_rad,
        sensor_x_mm=tuple(float(x) for x in proximal_sensor_x_mm(f, world_cfg.sensors.pitch_mm)),
        proximal_length_mm=f.proximal_length_mm,
    )


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _probe_record(
    rec: GraspRecord, est: StiffnessEstimate, finger: FingerModel, compression_mm: float
) -> dict:
    return {
        "load_change_n": rec.load_change_n[_GRASP].tolist(),
        "final_load_n": rec.final_load_n[_GRASP].tolist(),
        "distal_curl_load_n": finger.distal_curl_torque_nm / (finger.pulley_radius_mm * 1e-3),
        "paper_score_n": PaperRigidityClassifier(fingers=GRASP_FINGERS).score(rec),
        "motor_travel_rad": (rec.final_motor_rad - rec.initial_motor_rad)[_GRASP].tolist(),
        "firm_reached": all(rec.firm_reached.get(k, False) for k in GRASP_FINGERS),
        "touch_rules": {str(k): v for k, v in rec.touch_rules.items()},
        "second_squeeze": rec.second_squeeze,
        "compliance_mm_n": _finite(est.compliance_mm_n),
        "compliance_stderr_mm_n": _finite(est.stderr_mm_n),
        "stiffness_estimate_n_mm": _finite(est.stiffness_n_mm),
        "estimate_samples": est.samples,
        "probe_compression_mm": compression_mm,
    }


def rigidity_trial(spec: GraspSpec) -> GraspResult:
    """One grasp (a module-level function, so any executor can run it)."""
    world_cfg = HandWorldConfig()
    world = HandWorld(world_cfg)
    movement = lift_hold_carry(spec.roll)
    obs, obj = start_episode(
        world,
        spec.object,
        spec.seed,
        object_seed=spec.seed + 4243,
        mass_spread=spec.mass_spread,
        depth_jitter_mm=spec.depth_jitter_mm,
        movement=movement,
    )
    dt = world.control_dt_s
    finger = finger_model(world_cfg)
    probe = RigidityProbe(spec.probe, dt, StiffnessEstimator(finger))
    run = run_episode(world, obs, [Phase(supervised(probe), _PROBE_MAX_STEPS)])
    rec = probe.diagnostics().record
    result = GraspResult(
        spec,
        {
            "shape": obj.shape,
            "deformable": obj.deformable,
            "youngs_modulus_kpa": obj.youngs_modulus_kpa,
            "true_stiffness_n_mm": obj.squeeze_stiffness_n_mm if obj.deformable else None,
            "mass_kg": obj.mass_kg,
            "grasp_depth_mm": obj.grasp_depth_mm,
            "probe_time_s": run.phases[0].steps * dt,
            "touch_failed": bool(rec.touch_failed),
        },
    )
    if rec.touch_failed or rec.final_load_n is None:
        return result
    est = StiffnessEstimator(finger).estimate(rec)
    compression = float(world.ground_truth().compression_mm.sum())
    result.probe = _probe_record(rec, est, finger, compression)
    if spec.grip is not None:
        grip = _grip(spec, est, finger, result.hold, dt)
        result.hold.update(
            _hold(world, run.obs, grip, rec.touch_targets_rad, n_hold(movement, dt), spec)
        )
    return result


def n_hold(movement, dt: float) -> int:
    """Control periods of the hold: the movement and 0.2 s after it."""
    return int(round((movement.duration_s + 0.2) / dt))


def _grip(spec: GraspSpec, est: StiffnessEstimate, finger: FingerModel, out: dict, dt: float):
    """The hold's controller; a class-aware grip records the class it was given."""
    if spec.grip != CLASS_AWARE:
        return LoadGrip(spec.load_n, LoadGripConfig(), dt)
    clf = StiffnessClassifier(spec.stiffness_threshold, StiffnessEstimator(finger))
    # None (undecided): grip as for a rigid object
    called = clf.decide(est.compliance_mm_n)
    out["called_deformable"] = called
    return RigidityAwareGrip(
        bool(called), spec.rigid_load_n, spec.deformable_load_n, LoadGripConfig(), dt
    )


class _HoldMeter:
    """The hold's measurements after every world step: compression, grip force, slip."""

    def __init__(self) -> None:
        self.comp: list[float] = []
        self.force: list[float] = []
        self.slip = 0.0
        self.dropped = False

    def __call__(self, frame: Frame) -> None:
        truth = frame.next_truth
        self.comp.append(float(truth.compression_mm.sum()))
        self.force.append(float(truth.grip_force_n[_GRASP].mean()))
        self.slip = max(self.slip, truth.slip_mm)
        self.dropped = bool(truth.dropped)


def _hold_phases(grip: LoadGrip, touch_targets, n: int, meter: _HoldMeter) -> list[Phase]:
    """Release the probe's squeeze back to the touch grip (the distal links uncurl), close
    to the grip's load, let it settle, then hold through the movement."""
    dt = grip.dt_s
    load = grip.diagnostics().target_load_n

    def released(f: Frame) -> bool:
        loads = f.next_obs.motor_load_n[_GRASP]
        return f.step * dt >= _RELEASE_S[0] and loads.max() < _RELEASED_LOAD_SHARE * load

    guarded = supervised(grip)  # one supervisor over the grip's phases
    return [
        Phase(HoldTargets(touch_targets), int(round(_RELEASE_S[1] / dt)), until=released),
        Phase(guarded, int(round(_CLOSE_MAX_S / dt)), until=lambda f: not f.action.has(Tightened)),
        Phase(guarded, int(round(_SETTLE_S / dt))),
        Phase(guarded, 1, start_movement=True),
        Phase(guarded, n, until=lambda f: f.next_truth.dropped, on_frame=meter),
    ]


def _hold(world: HandWorld, obs, grip: LoadGrip, touch_targets, n: int, spec: GraspSpec) -> dict:
    """The hold after the probe (:func:`_hold_phases`) and what it measured."""
    load = grip.diagnostics().target_load_n
    grip.reset(touch_targets)
    meter = _HoldMeter()
    run_episode(world, obs, _hold_phases(grip, touch_targets, n, meter))
    comp, force, slip = meter.comp, meter.force, meter.slip
    return {
        "load_n": float(load),
        "dropped": meter.dropped,
        "max_slip_mm": float(slip),
        "held": bool(not meter.dropped and slip < spec.held_slip_mm),
        "hold_compression_mm": float(np.mean(comp)) if comp else 0.0,
        "max_compression_mm": float(np.max(comp)) if comp else 0.0,
        "hold_grip_n": float(np.median(force)) if force else 0.0,
    }
