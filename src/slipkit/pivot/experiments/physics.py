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
from slipkit.pivot.world import PivotWorld, PivotWorldConfig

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
#: the reference model sticks below this speed where friction can hold (rad/s)
_STICK_RAD_S = 1e-3
#: the gripper's tilt rate in the quasi-static probes (deg/s)
_TILT_DEG_S = 10.0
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
        """Final angle (deg) and the time it comes to rest (s; slower than
        ``_STICK_RAD_S`` from then on; NaN if it does not)."""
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
            if abs(w) >= _STICK_RAD_S:
                t_rest = math.nan
            elif math.isnan(t_rest):
                t_rest = t  # at rest (to within the threshold) from here, unless it moves
            if abs(w) < _STICK_RAD_S and abs(gravity) <= cap:
                w, alpha = 0.0, 0.0
            else:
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
    rate = _TILT_DEG_S
    physics = dataclasses.replace(
        cfg.world.physics, timestep_s=cfg.world.physics.timestep_s / dt_div
    )
    world = _world(cfg, obj, static=True, physics=physics, arm=_slow_arm(cfg))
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


def _slow_arm(cfg: PivotPhysicsConfig):
    """The arm tilting slowly (its acceleration must not load the grasp)."""
    return dataclasses.replace(
        cfg.world.arm, max_angular_speed_deg_s=_TILT_DEG_S, max_angular_accel_deg_s2=20.0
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
        criterion=f"onset torque within {cfg.force_tolerance_rel:.0%} of 2 mu_s(N) N sqrt(1 - k^2)",
        measurements=tuple(rows),
        passed=all(r.passed for r in rows),
        notes="Gravity off, the bar horizontal; a tangential load k x 2 mu N along the bar "
        "(no torque about the grasp) is held while a torque about the grasp axis is ramped "
        "over 4 s until the bar has turned 0.05 deg.",
    )


def _tilt_about_long_axis_deg(world: PivotWorld) -> float:
    """How far the bar has rolled about its long axis out of the pad plane (deg)."""
    y_axis = world.data.xmat[world.model.body("object").id].reshape(3, 3)[:, 1]
    return math.degrees(math.acos(min(1.0, abs(float(y_axis[1])))))


def _creep_run(cfg: PivotPhysicsConfig, force: float, seconds: float = 5.0):
    """Rotational creep at 90% of the limit: the bar held at the angle where gravity's
    torque is 90% of the limit torque. Returns (rate deg/s, roll deg, N drift)."""
    obj = cfg.world.object
    world = _world(cfg, obj, arm=_slow_arm(cfg))
    world.reset(seed=0, ee_angle_deg=0.0)
    settle = _run(world, 0.5, PivotCommand(grip_position=world.closing_for_force(force)))
    n = _mean_force(settle[-10:])
    weight = obj.mass_kg * G
    capacity = limit_torque_nm(cfg.world, obj, n, weight)
    lever = weight * obj.grasp_offset_mm * 1e-3
    angle = math.degrees(math.asin(min(1.0, 0.9 * capacity / lever)))
    # the gripper turns slowly to that angle, then holds
    _run(world, 1.0 + angle / _TILT_DEG_S, PivotCommand(ee_angle_deg=angle))
    start = world.ground_truth()
    roll0 = _tilt_about_long_axis_deg(world)
    trace = _run(world, seconds)
    rate = abs(_rel(trace[-1], angle) - _rel(start, angle)) / seconds
    drift = relative_error(_mean_force(trace[-10:]), _mean_force(trace[:10]))
    return rate, _tilt_about_long_axis_deg(world) - roll0, drift, angle


def _linear_creep_run(cfg: PivotPhysicsConfig, force: float, seconds: float = 5.0):
    """The hanging bar loaded to 90% of the linear limit: slide rate (mm/s)."""
    obj = cfg.world.object
    world = _world(cfg, obj)
    settle = _open(world, 180.0, force)
    n = _mean_force(settle[-10:])
    extra = 0.9 * 2.0 * obj.friction * n - obj.mass_kg * G
    world.set_external_load((0.0, 0.0, -max(extra, 0.0)), (0.0, 0.0, 0.0))
    _run(world, 0.5)
    start = np.array(world.ground_truth().slip_mm)
    _run(world, seconds)
    return float(np.linalg.norm(np.array(world.ground_truth().slip_mm) - start)) / seconds


def check_creep(cfg: PivotPhysicsConfig, progress=print) -> LawCheck:
    rows = []
    for force in cfg.grip_forces_n:
        rate, roll, drift, angle = _creep_run(cfg, force)
        cond = {"grip_n": force, "angle_deg": angle}
        rows.append(
            Measurement(
                {**cond, "what": "turn (deg/s)"}, 0.0, rate, rate, rate <= cfg.creep_limit_deg_s
            )
        )
        rows.append(Measurement({**cond, "what": "roll (deg)"}, 0.0, roll, roll, abs(roll) <= 0.5))
        rows.append(
            Measurement(
                {**cond, "what": "normal force drift"}, 0.0, drift, drift, abs(drift) <= 0.05
            )
        )
        slide = _linear_creep_run(cfg, force)
        rows.append(
            Measurement(
                {"grip_n": force, "angle_deg": 180.0, "what": "slide (mm/s)"},
                0.0,
                slide,
                slide,
                slide <= cfg.creep_limit_mm_s,
            )
        )
    progress("physics: creep done")
    return LawCheck(
        robot="pivot",
        law="creep",
        title="no creep below the limit (90% of the rotational or the linear limit, 5 s)",
        quantity="rate",
        unit="deg/s, mm/s, deg, relative",
        criterion=f"turn <= {cfg.creep_limit_deg_s:g} deg/s, slide <= "
        f"{cfg.creep_limit_mm_s:g} mm/s, roll <= 0.5 deg, normal force drift <= 5%",
        measurements=tuple(rows),
        passed=all(r.passed for r in rows),
        notes="Rotation: the gripper turns to the angle where gravity's torque is 90% of the "
        "limit torque and holds for 5 s. Slide: the hanging bar with a load of 90% of 2 mu N.",
    )


def _steady_speed(cfg: PivotPhysicsConfig, force: float, share: float, damping: bool):
    """Gravity off, the bar horizontal, a constant torque ``share`` x the limit torque:
    (predicted, measured) steady speed (deg/s) or, without damping, acceleration (deg/s^2)."""
    obj = cfg.world.object
    world = _world(cfg, obj, static=not damping)
    world.reset(seed=0, ee_angle_deg=90.0)
    _gravity_off(world)
    settle = _run(world, 0.4, PivotCommand(grip_position=world.closing_for_force(force)))
    n = _mean_force(settle[-10:])
    limit = limit_torque_nm(cfg.world, obj, n, 0.0)
    world.set_external_load((0.0, 0.0, 0.0), (0.0, share * limit, 0.0))
    trace = _run(world, 0.6)
    w = np.array([t.angular_velocity_deg_s for t in trace])
    excess = max(share - 1.0, 0.0) * limit
    if damping:
        predicted = math.degrees(excess / (cfg.world.pad.spin_damping * 2.0 * n))
        return n, predicted, float(np.mean(w[-20:]))
    predicted = math.degrees(excess / _inertia_about_grasp(obj))
    early = slice(3, 23)  # while the speed (and the centripetal load) is still small
    t = np.arange(len(w))[early] * CONTROL_DT_S
    return n, predicted, float(np.polyfit(t, w[early], 1)[0])


def check_dissipation(cfg: PivotPhysicsConfig, progress=print) -> LawCheck:
    rows = []
    force = cfg.grip_forces_n[len(cfg.grip_forces_n) // 2]
    for damping in (True, False):
        for share in (0.5, 0.9, 1.5, 2.0, 3.0):
            n, predicted, measured = _steady_speed(cfg, force, share, damping)
            if predicted == 0.0:
                err = abs(measured)
                ok = err <= 0.05  # deg/s or deg/s^2: no slip
            else:
                err = relative_error(measured, predicted)
                ok = abs(err) <= cfg.speed_tolerance_rel
            law = "steady speed (deg/s)" if damping else "acceleration (deg/s^2)"
            rows.append(
                Measurement(
                    {
                        "model": "Coulomb + viscous" if damping else "Coulomb",
                        "torque/limit": share,
                        "N_per_pad": n,
                        "what": law,
                    },
                    predicted,
                    measured,
                    err,
                    ok,
                )
            )
    progress("physics: dissipation done")
    return LawCheck(
        robot="pivot",
        law="dissipation",
        title="dissipation in slip: Coulomb + viscous rubber (and pure Coulomb with it off)",
        quantity="speed or acceleration",
        unit="relative deviation (absolute below the limit)",
        criterion=f"within {cfg.speed_tolerance_rel:.0%}; no motion (<= 0.05) below the limit",
        measurements=tuple(rows),
        passed=all(r.passed for r in rows),
        notes="Gravity off, the bar horizontal, a constant torque about the grasp axis. With "
        "the rubber's viscous term the bar reaches (T - T_limit) / (spin_damping x 2 N); with "
        "it off (pure Coulomb) it accelerates at (T - T_limit) / I about the grasp point.",
    )


@dataclass(frozen=True)
class _Slip:
    """One scripted slip measured in the world: opening at 10 deg, re-close (optional)."""

    open_to_90_s: float
    peak_speed_deg_s: float
    command: tuple[float, float, float, float] | None  # (time, angle, speed, N) at re-close
    final_deg: float
    stop_s: float
    hold_n: float


def _scripted_slip(
    cfg: PivotPhysicsConfig,
    speed_mm_s: float | None,
    latency_s: float,
    dt_div: int = 1,
    seconds: float = 4.0,
) -> _Slip:
    """Open from a firm hold at 10 deg to ``open_force_n``; re-close to the hold when the
    true angle reaches ``reclose_deg`` at ``speed_mm_s`` (None: never)."""
    g = cfg.world.gripper
    physics = dataclasses.replace(
        cfg.world.physics, timestep_s=cfg.world.physics.timestep_s / dt_div
    )
    gripper = dataclasses.replace(g, command_latency_s=latency_s)
    world = _world(cfg, physics=physics, gripper=gripper)
    world.reset(seed=0, ee_angle_deg=10.0)
    hold = world.closing_for_force(cfg.world.hold_force_n)
    world.step(PivotCommand(grip_position=world.closing_for_force(cfg.open_force_n)))
    command, t90, peak, trace = None, math.nan, 0.0, []
    for i in range(int(round(seconds / CONTROL_DT_S))):
        truth = world.ground_truth()
        trace.append(truth)
        peak = max(peak, abs(truth.angular_velocity_deg_s))
        if math.isnan(t90) and truth.angle_deg >= 90.0:
            t90 = (i + 1) * CONTROL_DT_S
        cmd = None
        if command is None and speed_mm_s is not None and truth.angle_deg >= cfg.reclose_deg:
            setting = (speed_mm_s - g.speed_min_mm_s) / (g.speed_max_mm_s - g.speed_min_mm_s)
            cmd = PivotCommand(grip_position=hold, grip_speed=int(round(255 * min(1, setting))))
            command = (
                truth.time_s,
                truth.angle_deg,
                truth.angular_velocity_deg_s,
                float(truth.normal_force_n.mean()),
            )
        world.step(cmd)
    final = trace[-1].angle_deg
    moving = [t.time_s for t in trace if abs(t.angular_velocity_deg_s) > 1.0]
    stop = (moving[-1] - command[0]) if (command and moving) else math.nan
    return _Slip(t90, peak, command, final, stop, float(trace[-1].normal_force_n.mean()))


def _predicted_reclose(cfg: PivotPhysicsConfig, slip: _Slip, speed_mm_s: float, latency_s: float):
    """The one-degree-of-freedom model from the re-close command on: the normal force
    rises at servo stiffness x finger speed after the latency, up to the hold's."""
    t0, theta, omega, n0 = slip.command
    rise = cfg.world.gripper.servo_stiffness_n_m * speed_mm_s * 1e-3
    # the command waits out the latency, then the servo reference moves at the finger speed
    start = latency_s + CONTROL_DT_S / 2.0

    def force(t: float) -> float:
        return min(slip.hold_n, n0 + rise * max(0.0, t - start))

    return ReferencePivot(cfg.world, cfg.world.object).run(theta, omega, force, 1.0)


def check_reclose(cfg: PivotPhysicsConfig, progress=print) -> LawCheck:
    rows = []
    for latency in cfg.latencies_s:
        for speed in cfg.finger_speeds_mm_s:
            slip = _scripted_slip(cfg, speed, latency)
            if slip.command is None:
                continue
            final, stop = _predicted_reclose(cfg, slip, speed, latency)
            over_pred, over_meas = final - slip.command[1], slip.final_deg - slip.command[1]
            err = over_meas - over_pred
            tol = max(cfg.rest_tolerance_deg, cfg.rest_tolerance_rel * abs(over_pred))
            rows.append(
                Measurement(
                    {
                        "finger_mm_s": speed,
                        "latency_ms": latency * 1e3,
                        "speed_at_cmd_deg_s": slip.command[2],
                        "stop_s_measured": slip.stop_s,
                        "stop_s_predicted": stop,
                    },
                    over_pred,
                    over_meas,
                    err,
                    abs(err) <= tol,
                )
            )
        progress(f"physics: re-close at {latency * 1e3:g} ms latency done")
    return LawCheck(
        robot="pivot",
        law="reclose",
        title="re-close: overshoot after the command vs finger speed and latency",
        quantity="overshoot",
        unit="deg",
        criterion=f"within {cfg.rest_tolerance_rel:.0%} or {cfg.rest_tolerance_deg:g} deg of "
        "the one-degree-of-freedom model",
        measurements=tuple(rows),
        passed=bool(rows) and all(r.passed for r in rows),
        notes=f"Opening at 10 deg to {cfg.open_force_n:g} N, re-close to the hold when the "
        f"bar passes {cfg.reclose_deg:g} deg. Prediction: the bar about the grasp point under "
        "gravity, the limit surface and the viscous term, the normal force rising at servo "
        "stiffness x finger speed after the latency (a one-degree-of-freedom model of the "
        "same law, integrated at 0.1 ms).",
    )


def check_timestep(cfg: PivotPhysicsConfig, progress=print) -> LawCheck:
    rows = []
    obj = cfg.world.object
    base_speed = cfg.finger_speeds_mm_s[-1]
    results = {}
    for div in cfg.timestep_divisors:
        rest = [_tilt_onset(cfg, obj, f, div)[0] for f in cfg.grip_forces_n]
        slip = _scripted_slip(cfg, base_speed, cfg.world.gripper.command_latency_s, div)
        results[div] = (rest, slip)
        progress(f"physics: step / {div} done")
    ref_rest, ref_slip = results[cfg.timestep_divisors[-1]]
    dt_ms = cfg.world.physics.timestep_s * 1e3
    for div, (rest, slip) in results.items():
        cond = {"timestep_ms": dt_ms / div}
        for f, a, a_ref in zip(cfg.grip_forces_n, rest, ref_rest, strict=True):
            err = a - a_ref
            rows.append(
                Measurement(
                    {**cond, "what": f"rest angle at {f:g} N (deg)"},
                    a_ref,
                    a,
                    err,
                    abs(err) <= cfg.convergence_deg,
                )
            )
        err = relative_error(slip.open_to_90_s, ref_slip.open_to_90_s)
        rows.append(
            Measurement(
                {**cond, "what": "opening to 90 deg (s)"},
                ref_slip.open_to_90_s,
                slip.open_to_90_s,
                err,
                abs(err) <= cfg.convergence_rel,
            )
        )
        err = slip.final_deg - ref_slip.final_deg
        rows.append(
            Measurement(
                {**cond, "what": "final angle after re-close (deg)"},
                ref_slip.final_deg,
                slip.final_deg,
                err,
                abs(err) <= cfg.convergence_deg,
            )
        )
    return LawCheck(
        robot="pivot",
        law="timestep",
        title="timestep convergence: rest angles, slip duration, final angle",
        quantity="value at the finest step",
        unit="deg or relative",
        criterion=f"angles within {cfg.convergence_deg:g} deg and the slip's duration within "
        f"{cfg.convergence_rel:.0%} of the finest step's",
        measurements=tuple(rows),
        passed=all(r.passed for r in rows),
        notes="The same protocols at the default step divided by "
        + ", ".join(str(d) for d in cfg.timestep_divisors)
        + "; each compared with the finest.",
    )


# ---------------------------------------------------------------------- suite
CHECKS: dict[str, Callable[..., LawCheck]] = {
    "coulomb_onset": check_coulomb_onset,
    "limit_surface": check_limit_surface,
    "rest_angle": check_rest_angle,
    "creep": check_creep,
    "dissipation": check_dissipation,
    "reclose": check_reclose,
    "timestep": check_timestep,
}


def _plot(check: LawCheck, out_dir: Path) -> str:
    """Predicted vs measured (or, for bounds, measured against the bound); file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 4.0))
    pred = np.array([m.predicted for m in check.measurements], dtype=float)
    meas = np.array([m.measured for m in check.measurements], dtype=float)
    ok = np.array([m.passed for m in check.measurements])
    if np.allclose(pred, 0.0):
        labels = [str(m.conditions.get("what", i)) for i, m in enumerate(check.measurements)]
        ax.bar(range(len(meas)), np.abs(meas), color=np.where(ok, "tab:green", "tab:red"))
        ax.set_xticks(range(len(meas)), labels, rotation=70, fontsize=6)
        ax.set_ylabel(f"measured ({check.unit})")
        ax.set_yscale("symlog", linthresh=1e-3)
    else:
        lo, hi = float(min(pred.min(), meas.min())), float(max(pred.max(), meas.max()))
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="prediction")
        ax.scatter(pred[ok], meas[ok], s=14, c="tab:green", label="within tolerance")
        if (~ok).any():
            ax.scatter(pred[~ok], meas[~ok], s=18, c="tab:red", marker="x", label="outside")
        ax.set_xlabel(f"predicted {check.quantity}")
        ax.set_ylabel(f"measured {check.quantity}")
        ax.legend(fontsize=7)
    ax.set_title(check.title, fontsize=8)
    fig.tight_layout()
    name = f"pivot_{check.law}.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def run_pivot_physics(
    cfg: PivotPhysicsConfig,
    out_dir: Path,
    progress: Callable[[str], None] = print,
    laws: Sequence[str] | None = None,
) -> list[LawCheck]:
    """Measure every law (or those named in ``laws``), write one plot per law into
    ``out_dir``, and return the checks."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    checks = []
    for name in laws or CHECKS:
        check = CHECKS[name](cfg, progress)
        checks.append(dataclasses.replace(check, plot=_plot(check, out_dir)))
    return checks
