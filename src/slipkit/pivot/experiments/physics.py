"""Physics validation of the pivot world: each friction law against its prediction.

The pads follow a soft-finger contact law (:class:`~slipkit.pivot.world.PadConfig`): per
pad, the elliptic limit surface ``(f / (mu N))^2 + (tau / (mu_s(N) N))^2 <= 1`` with the
Hertzian spin coefficient ``mu_s(N) = 3 pi / 16 * mu * a(N)``, ``a(N) = a_ref (N /
N_ref)^(1/3)``, and while sliding a load-proportional viscous resistance. The suite
measures the MuJoCo world against that law and against the rigid-body mechanics it
implies:

* ``coulomb_onset``: a hanging bar held at N per pad slides when its load exceeds 2 mu N;
* ``limit_surface``: with gravity off, the torque at which the bar starts to turn under a
  held tangential load ``k * 2 mu N`` is ``2 mu_s(N) N sqrt(1 - k^2)``;
* ``rest_angle``: tilting the gripper slowly, the bar starts to turn at the angle where
  gravity's torque and load reach the limit surface, over grip force x mass x offset;
* ``creep``: held at 90% of the rotational or linear limit, it does not move;
* ``dissipation``: with gravity off, a constant torque below the limit gives no slip and
  above it the steady speed of the Coulomb + viscous law;
* ``reclose``: after an opening, a re-close at a chosen angle stops the bar where a
  one-degree-of-freedom model of the same law and of the gripper's servo predicts, over
  finger speed (the Robotiq 2F-85's 20-150 mm/s) and command latency;
* ``timestep``: halving and quartering the physics step leaves rest angles, the slip's
  duration and the angle after a re-close unchanged.

Every prediction uses the measured normal force and the object's true parameters: the
suite validates the simulator, it is not a controller.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import param, validate
from slipkit.core.validation import LawCheck, Measurement, relative_error
from slipkit.pivot.interface import CONTROL_DT_S, PivotCommand
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.world import ArmConfig, PhysicsConfig, PivotWorld, PivotWorldConfig

__all__ = [
    "PivotPhysicsConfig",
    "run_pivot_physics",
    "limit_torque_nm",
    "rest_angle_deg",
    "ReferencePivot",
]

G = 9.81
#: slip onset: the grasped point has slid this far, or the bar has turned this much
_ONSET_MM = 0.05
_ONSET_DEG = 0.05
#: a bar whose angle changes less than this per control step is still (deg)
_STILL_DEG = 2e-4


@dataclass(frozen=True)
class PivotPhysicsConfig:
    """The pivot world's validation sweep (the world itself: ``world``)."""

    world: PivotWorldConfig = param(PivotWorldConfig(), doc="The world under test.")
    grip_forces_n: tuple[float, ...] = param(
        (2.0, 4.0, 8.0), unit="N", gt=0.0, le=50.0, doc="Grip forces per pad of the sweeps."
    )
    masses_kg: tuple[float, ...] = param(
        (0.15, 0.2, 0.3), unit="kg", ge=0.01, le=2.0, doc="Bar masses of the rest-angle grid."
    )
    offsets_mm: tuple[float, ...] = param(
        (30.0, 50.0, 70.0), unit="mm", ge=0.0, le=200.0, doc="Grasp offsets of the grid."
    )
    frictions: tuple[float, ...] = param(
        (0.8, 1.2), ge=0.05, le=2.0, doc="Friction coefficients of the slip-onset sweep."
    )
    tangential_shares: tuple[float, ...] = param(
        (0.0, 0.4, 0.7, 0.9), ge=0.0, lt=1.0, doc="Held tangential load / linear limit."
    )
    finger_speeds_mm_s: tuple[float, ...] = param(
        (20.0, 85.0, 150.0), unit="mm/s", gt=0.0, le=500.0, doc="Re-close finger speeds."
    )
    latencies_s: tuple[float, ...] = param(
        (0.0, 0.03), unit="s", ge=0.0, le=0.2, doc="Re-close command latencies."
    )
    open_force_n: float = param(
        2.0, unit="N", gt=0.0, le=20.0, doc="Grip force per pad of the openings (slips)."
    )
    reclose_deg: float = param(90.0, unit="deg", ge=20.0, le=170.0, doc="Re-close angle.")
    timestep_divisors: tuple[int, ...] = param(
        (1, 2, 4), ge=1, le=8, doc="The physics step divided by these in the convergence law."
    )
    rest_tolerance_rel: float = param(0.15, gt=0.0, le=1.0, doc="Rest angles: relative.")
    rest_tolerance_deg: float = param(2.0, unit="deg", gt=0.0, le=20.0, doc="...or absolute.")
    force_tolerance_rel: float = param(
        0.10, gt=0.0, le=1.0, doc="Slip onset and limit surface: relative tolerance."
    )
    creep_limit_deg_s: float = param(0.02, unit="deg/s", gt=0.0, le=10.0, doc="Creep bound.")
    creep_limit_mm_s: float = param(0.02, unit="mm/s", gt=0.0, le=10.0, doc="Linear creep bound.")
    speed_tolerance_rel: float = param(0.15, gt=0.0, le=1.0, doc="Steady slip speed tolerance.")
    convergence_deg: float = param(1.5, unit="deg", gt=0.0, le=20.0, doc="Step halving: angles.")
    convergence_rel: float = param(0.05, gt=0.0, le=1.0, doc="Step halving: slip duration.")

    def __post_init__(self) -> None:
        validate(self)

    def quick(self) -> PivotPhysicsConfig:
        return dataclasses.replace(
            self,
            grip_forces_n=(2.0, 6.0),
            masses_kg=(0.15, 0.3),
            offsets_mm=(30.0, 70.0),
            frictions=(1.2,),
            tangential_shares=(0.0, 0.7),
            finger_speeds_mm_s=(20.0, 150.0),
            latencies_s=(0.0,),
            timestep_divisors=(1, 2),
        )


# ---------------------------------------------------------------------- the law
def limit_torque_nm(cfg: PivotWorldConfig, obj: ObjectSpec, n_per_pad: float, tangential_n: float):
    """Torque (both pads, N m) the grasp holds at a normal force per pad while it also
    carries a tangential load (both pads, N): the elliptic limit surface."""
    mu = obj.friction
    share = tangential_n / (2.0 * mu * n_per_pad)
    if share >= 1.0:
        return 0.0
    spin = float(cfg.pad.spin_coefficient_m(mu, n_per_pad))
    return 2.0 * spin * n_per_pad * math.sqrt(1.0 - share**2)


def rest_angle_deg(cfg: PivotWorldConfig, obj: ObjectSpec, n_per_pad: float) -> float:
    """The largest angle from vertical at which the grasp holds the bar (gravity's torque
    ``m g r sin(theta)`` and its weight on the limit surface); 90 if it holds everywhere."""
    weight = obj.mass_kg * G
    capacity = limit_torque_nm(cfg, obj, n_per_pad, weight)
    lever = weight * obj.grasp_offset_mm * 1e-3
    return 90.0 if capacity >= lever else math.degrees(math.asin(capacity / lever))


def _inertia_about_grasp(obj: ObjectSpec) -> float:
    m, length = obj.mass_kg, obj.length_mm * 1e-3
    if obj.shape == "box":
        i_com = m * (length**2 + (obj.width_mm * 1e-3) ** 2) / 12.0
    else:
        i_com = m * (3.0 * (obj.thickness_mm * 0.5e-3) ** 2 + length**2) / 12.0
    return i_com + m * (obj.grasp_offset_mm * 1e-3) ** 2


@dataclass(frozen=True)
class ReferencePivot:
    """A one-degree-of-freedom model of the same law: the bar turns about the grasp point
    under gravity, held by the limit surface (with the load the contact carries, weight
    plus the centre of mass's acceleration) and the rubber's viscous spin resistance;
    the normal force follows a given function of time. Integrated with a small fixed step."""

    cfg: PivotWorldConfig
    obj: ObjectSpec
    dt: float = 1e-4

    def run(
        self,
        theta_deg: float,
        omega_deg_s: float,
        normal_force: Callable[[float], float],
        duration_s: float,
    ) -> tuple[float, float]:
        """Final angle (deg) and the time it comes to rest (s, NaN if it does not)."""
        obj, pad = self.obj, self.cfg.pad
        m, r = obj.mass_kg, obj.grasp_offset_mm * 1e-3
        inertia = _inertia_about_grasp(obj)
        th, w = math.radians(theta_deg), math.radians(omega_deg_s)
        t, t_rest, alpha = 0.0, math.nan, 0.0
        while t < duration_s:
            n = normal_force(t)
            # the contact's load: weight plus m a_com (tangential r alpha, centripetal r w^2)
            ax = m * (r * alpha * math.cos(th) - r * w * w * math.sin(th))
            az = m * (-r * alpha * math.sin(th) - r * w * w * math.cos(th)) + m * G
            cap = limit_torque_nm(self.cfg, obj, n, math.hypot(ax, az))
            gravity = m * G * r * math.sin(th)
            if w == 0.0 and abs(gravity) <= cap:
                alpha = 0.0
                if math.isnan(t_rest):
                    t_rest = t
            else:
                t_rest = math.nan
                drive = gravity - math.copysign(cap, w if w != 0.0 else gravity)
                alpha = (drive - pad.spin_damping * 2.0 * n * w) / inertia
                w_new = w + alpha * self.dt
                w = 0.0 if w != 0.0 and w_new * w < 0.0 else w_new
                th += w * self.dt
            t += self.dt
        return math.degrees(th), t_rest


# ---------------------------------------------------------------------- probes
def _world(
    cfg: PivotPhysicsConfig, obj: ObjectSpec | None = None, static: bool = False, **changes
) -> PivotWorld:
    """A world for a probe; ``static``: the rubber's viscous term off (the static limits
    are measured without it: it acts only while the object slides, and would delay the
    onset's detection)."""
    if static:
        changes["pad"] = dataclasses.replace(cfg.world.pad, spin_damping=0.0, slide_damping=0.0)
    base = dataclasses.replace(cfg.world, accel_noise_m_s2=0.0, **changes)
    if obj is not None:
        base = dataclasses.replace(base, object=obj)
    return PivotWorld(base)


def _run(world: PivotWorld, seconds: float, command: PivotCommand | None = None, ee=None):
    """Step for ``seconds``; the truth of every control step (and the end-effector's
    angle of each in ``ee``)."""
    out = []
    for i in range(int(round(seconds / CONTROL_DT_S))):
        world.step(command if i == 0 else None)
        out.append(world.ground_truth())
        if ee is not None:
            ee.append(world.ee_angle_deg)
    return out


def _open(world: PivotWorld, start_deg: float, force_n: float, settle_s: float = 0.4):
    """Firm hold at ``start_deg``, then the closing value of ``force_n``; returns the
    truth of the settling steps."""
    world.reset(seed=0, ee_angle_deg=start_deg)
    return _run(world, settle_s, PivotCommand(grip_position=world.closing_for_force(force_n)))


def _mean_force(trace) -> float:
    return float(np.mean([t.normal_force_n.mean() for t in trace]))


def _rel(truth, ee_deg: float) -> float:
    return truth.angle_deg - ee_deg


def _onset_index(values: Sequence[float], ref: float, threshold: float) -> int | None:
    for i, v in enumerate(values):
        if abs(v - ref) > threshold:
            return i
    return None


def _tilt_onset(cfg: PivotPhysicsConfig, obj: ObjectSpec, force_n: float, dt_div: int = 1):
    """Tilt the gripper slowly from vertical with the grip at ``force_n``; the bar's angle
    when it starts to turn in the fingers, and the mean normal force per pad."""
    rate = 10.0
    physics = dataclasses.replace(
        cfg.world.physics, timestep_s=cfg.world.physics.timestep_s / dt_div
    )
    arm = dataclasses.replace(
        cfg.world.arm, max_angular_speed_deg_s=rate, max_angular_accel_deg_s2=20.0
    )
    world = _world(cfg, obj, static=True, physics=physics, arm=arm)
    settle = _open(world, 0.0, force_n)
    ref = _rel(settle[-1], 0.0)
    ee: list[float] = []
    trace = _run(world, 100.0 / rate, PivotCommand(ee_angle_deg=98.0), ee)
    rel = [_rel(t, a) for t, a in zip(trace, ee, strict=True)]
    i = _onset_index(rel, ref, _ONSET_DEG)
    if i is not None:  # back to where the turn under gravity began (from rest)
        while i > 1 and rel[i - 1] - rel[i - 2] > _STILL_DEG:
            i -= 1
    n = _mean_force(trace[: i if i else len(trace)])
    return (trace[i].angle_deg if i is not None else 90.0), n


def check_rest_angle(cfg: PivotPhysicsConfig, progress=print) -> LawCheck:
    rows = []
    for force in cfg.grip_forces_n:
        for mass in cfg.masses_kg:
            for offset in cfg.offsets_mm:
                obj = cfg.world.object.with_(mass_kg=mass, grasp_offset_mm=offset)
                measured, n = _tilt_onset(cfg, obj, force)
                predicted = rest_angle_deg(cfg.world, obj, n)
                err = measured - predicted
                ok = abs(err) <= max(cfg.rest_tolerance_deg, cfg.rest_tolerance_rel * predicted)
                rows.append(
                    Measurement(
                        {"grip_n": force, "N_per_pad": n, "mass_kg": mass, "offset_mm": offset},
                        predicted,
                        measured,
                        err,
                        ok,
                    )
                )
        progress(f"physics: rest angles at {force:g} N done")
    return LawCheck(
        robot="pivot",
        law="rest_angle",
        title="rest angle: where gravity's torque and load reach the limit surface",
        quantity="angle",
        unit="deg",
        criterion=f"within {cfg.rest_tolerance_rel:.0%} or {cfg.rest_tolerance_deg:g} deg",
        measurements=tuple(rows),
        passed=all(r.passed for r in rows),
        notes="The gripper tilts at 10 deg/s from vertical with the grip held; the angle is "
        "the bar's when it has turned 0.05 deg in the fingers. Prediction: "
        "asin(limit torque at the bar's weight / (m g r)).",
    )


def _gravity_off(world: PivotWorld) -> None:
    world.model.opt.gravity[:] = 0.0


def _load_ramp(world, n_steps, load_fn, watch_fn, threshold):
    """Ramp an external load (``load_fn(step) -> (force, torque)``) until ``watch_fn``
    moves by more than ``threshold``; the step index of the onset (or None)."""
    ref = watch_fn(world.ground_truth())
    for i in range(n_steps):
        force, torque = load_fn(i)
        world.set_external_load(force, torque)
        world.step()
        if abs(watch_fn(world.ground_truth()) - ref) > threshold:
            return i
    return None


def check_coulomb_onset(cfg: PivotPhysicsConfig, progress=print) -> LawCheck:
    rows = []
    steps = 400
    for mu in cfg.frictions:
        for force in cfg.grip_forces_n:
            obj = cfg.world.object.with_(friction=mu)
            world = _world(cfg, obj, static=True)
            settle = _open(world, 180.0, force)
            n = _mean_force(settle[-10:])
            weight = obj.mass_kg * G
            limit = 2.0 * mu * n
            top = 1.5 * limit
            onset = _load_ramp(
                world,
                steps,
                lambda i, w=weight, t=top: ((0.0, 0.0, -(t - w) * i / steps), (0.0, 0.0, 0.0)),
                lambda tr: float(np.linalg.norm(tr.slip_mm)),
                _ONSET_MM,
            )
            load = weight + (top - weight) * (onset if onset is not None else steps) / steps
            err = relative_error(load, limit)
            rows.append(
                Measurement(
                    {"friction": mu, "grip_n": force, "N_per_pad": n},
                    limit,
                    load,
                    err,
                    abs(err) <= cfg.force_tolerance_rel,
                )
            )
    progress("physics: Coulomb slip onset done")
    return LawCheck(
        robot="pivot",
        law="coulomb_onset",
        title="linear slip onset of a hanging bar at 2 mu N",
        quantity="load",
        unit="N (relative deviation)",
        criterion=f"load at onset within {cfg.force_tolerance_rel:.0%} of 2 mu N",
        measurements=tuple(rows),
        passed=all(r.passed for r in rows),
        notes="The bar hangs below the grasp (no gravity torque); a downward load is ramped "
        "over 4 s until the grasped point has slid 0.05 mm.",
    )


def check_limit_surface(cfg: PivotPhysicsConfig, progress=print) -> LawCheck:
    rows = []
    steps = 400
    obj = cfg.world.object
    mu = obj.friction
    for force in cfg.grip_forces_n:
        for share in cfg.tangential_shares:
            world = _world(cfg, obj, static=True)
            world.reset(seed=0, ee_angle_deg=90.0)
            _gravity_off(world)
            settle = _run(world, 0.4, PivotCommand(grip_position=world.closing_for_force(force)))
            n = _mean_force(settle[-10:])
            tangential = share * 2.0 * mu * n
            predicted = limit_torque_nm(cfg.world, obj, n, tangential)
            top = 1.5 * predicted + 1e-4
            onset = _load_ramp(
                world,
                steps,
                lambda i, f=tangential, t=top: ((f, 0.0, 0.0), (0.0, t * i / steps, 0.0)),
                lambda tr: tr.angle_deg,
                _ONSET_DEG,
            )
            measured = top * (onset if onset is not None else steps) / steps
            err = relative_error(measured, predicted)
            rows.append(
                Measurement(
                    {"grip_n": force, "N_per_pad": n, "tangential_share": share},
                    predicted * 1e3,
                    measured * 1e3,
                    err,
                    abs(err) <= cfg.force_tolerance_rel,
                )
            )
        progress(f"physics: limit surface at {force:g} N done")
    return LawCheck(
        robot="pivot",
        law="limit_surface",
        title="soft-finger limit surface: torque capacity vs normal force and tangential load",
        quantity="torque (mN m)",
        unit="relative deviation",
        criterion=f"onset torque within {cfg.force_tolerance_rel:.0%} of "
        "2 mu_s(N) N sqrt(1 - k^2)",
        measurements=tuple(rows),
        passed=all(r.passed for r in rows),
        notes="Gravity off, the bar horizontal; a tangential load k x 2 mu N along the bar "
        "(no torque about the grasp) is held while a torque about the grasp axis is ramped "
        "over 4 s until the bar has turned 0.05 deg.",
    )
