"""Physics validation of the hand world (paper 001): each law against its prediction.

The hand holds an object between two opposing fingers (0 and 2) by friction at contact
points whose normals the fingers' geometry sets. The suite measures the MuJoCo world
against the friction law and the sensor model:

* ``holding_force``: the least grip that holds an object, per hand orientation, object
  and mass, against the friction law combined with the fingers' contact geometry;
* ``squeeze_out``: a rigid sphere is squeezed out of the grasp where the contact normals
  push it out beyond the friction cone, drawn in where they push it in beyond it, and
  held where friction can balance them (swept over grasp depth, tightening, friction);
* ``barometer_response``: a barometer's reading per newton and its rate of change with
  the contact's motion, on a sensor and between two, against the sensor model (and
  whether the paper's explanation of slow detection between sensors follows from it);
* ``timestep``: halving the physics step leaves the least holding grip and the slip
  after its onset unchanged.

The friction law with the contact geometry
------------------------------------------
Each finger-object contact ``i`` sits at ``r_i`` (from the object's centre of mass) with
unit normal ``n_i`` into the object and normal force ``N_i``; Coulomb friction allows a
tangential force ``|t_i| <= mu N_i`` and, with MuJoCo's elliptic cone (condim 4), a moment
about the normal ``|s_i| <= mu_s N_i`` sharing the same cone:
``(|t_i| / mu)^2 + (s_i / mu_s)^2 <= N_i^2``. The object is held while some set of friction
forces balances its weight ``m g`` (and any pull) together with the normal forces::

    sum_i (N_i n_i + t_i) + m g = 0,    sum_i r_i x (N_i n_i + t_i) + s_i n_i = 0.

The least utilisation ``u* = min max_i |(t_i, s_i)|_cone / N_i`` over the balancing
friction forces (:func:`friction_utilisation`) says how much of the friction the load needs;
slip must begin where ``u*`` reaches 1. For two flat, parallel contacts with the centre of
mass on their line this is the textbook least grip ``N = m g / (2 mu)``; the fingers'
geometry changes it in two ways that the suite's prediction carries and the textbook law
does not:

* the wedge: converging links tilt the normals by ``theta`` towards the palm. Fingers down
  (roll 0) the normals then carry part of the weight, ``N = m g / (2 (mu cos(theta) +
  sin(theta)))``; fingers horizontal (roll 90) their push into the palm must be held by
  friction too, ``N = m g / (2 sqrt(mu^2 - tan(theta)^2))`` (one contact per finger);
* the lever: the weight acts at the centre of mass, off the contact points (by ``R
  sin(theta)`` on a cylinder), so the contact must also resist a moment about the grasp
  axis, which costs the same friction.

What the prediction takes from the simulation is the contact geometry (points and normals)
and how each finger's normal force is shared between its contact points (statically
indeterminate; the rubber's compliance decides it). It takes no friction force and no
motion: the measured least grip is where the object starts to slide (its speed in the hand
above the world's slip label), the predicted one where the friction cones saturate (``u*``
extrapolated to 1 from the part of the ramp where the object is still held at rest).

Squeeze-out
-----------
With gravity off (the geometry alone), two symmetric contacts whose normals make an angle
``alpha`` with the grasp axis need ``tan(alpha) = u* mu`` of friction: the sphere is held
while ``tan|alpha| < mu`` and pushed along the approach axis otherwise, out of the hand if
the contacts lie on the palm side of its equator (``alpha > 0``: a fingertip grasp, the
tips curling under the sphere as the links curl), into it if they lie beyond (``alpha <
0``: the converging links of a grasp on the proximal links, a wedge that opens towards the
palm). The suite reads ``u*`` and the push's sign from the contacts at the end of a
tightening with the sphere pinned, then releases it: out, in or held must follow.

Every prediction uses the world's own contact geometry and the object's true parameters:
the suite validates the simulator, it is not a controller.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.validation import LawCheck, Measurement, relative_error
from slipkit.hand.interface import CONTROL_DT_S, GRASP_FINGERS, N_PROXIMAL, HandCommand
from slipkit.hand.movement import Movement
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS, HandObjectSpec
from slipkit.hand.sensors.barometer import BarometerConfig, BarometerRow, FaultConfig
from slipkit.hand.world import (
    HandWorld,
    HandWorldConfig,
    ObjectContacts,
    distal_sensor_x_mm,
    proximal_sensor_x_mm,
)

__all__ = [
    "HandPhysicsConfig",
    "run_hand_physics",
    "friction_utilisation",
    "CHECKS",
]

_BY_NAME = {o.name: o for o in DEFAULT_HAND_OBJECTS}
#: closing until touch: motor speed (rad per control step) and the grip that counts as touch
_CLOSE_STEP_RAD = 0.005
_TOUCH_N = 0.3
_SETTLE_CLOSE_S = 0.08
#: the holding-force ramp: control steps before the onset whose grip is measured, and the
#: lift off the table (mm, s) and settling (s) before the ramp
_PRE_ONSET_STEPS = 10
_LIFT_MM, _LIFT_S, _SETTLE_S = 40.0, 0.4, 0.3
#: the friction utilisation along a ramp is evaluated every this many control steps, and
#: fitted where it lies in this range (held at rest, clear of the onset's stick-slip)
_U_EVERY = 4
_U_FIT = (0.75, 0.97)
#: squeeze-out: a sphere that moved less than this along the approach axis was held (mm)
_HELD_MM = 3.0
#: the barometer probe's sensitivity (counts/N), high so that integer counts resolve slopes
_PROBE_COUNTS_PER_N = 1000.0


@dataclass(frozen=True)
class HandPhysicsConfig:
    """The hand world's validation sweep (the world itself: ``world``)."""

    world: HandWorldConfig = param(HandWorldConfig(), doc="The world under test.")
    seed: int = param(0, ge=0, le=2**31 - 1, doc="Seed of the probes' worlds (sensor draws).")
    rolls_deg: tuple[float, ...] = param(
        (0.0, 45.0, 90.0),
        unit="deg",
        ge=-180.0,
        le=180.0,
        doc="Hand orientations of the holding-force sweep (0 = fingers down).",
    )
    masses_kg: tuple[float, ...] = param(
        (0.15, 0.3, 0.6), unit="kg", ge=0.01, le=2.0, doc="Object masses of the sweep."
    )
    hold_objects: tuple[HandObjectSpec, ...] = param(
        (_BY_NAME["cylinder"], _BY_NAME["sphere"]),
        doc="Objects of the holding-force sweep (a box leans on the palm as it slides: "
        "a support the law's fingers-only grip does not measure).",
    )
    start_grip_factor: float = param(
        2.0,
        gt=1.0,
        le=10.0,
        doc="The ramp starts at this multiple of the textbook least grip m g / (2 mu).",
    )
    ramp_s: float = param(
        2.5,
        unit="s",
        gt=0.2,
        le=20.0,
        doc="The motor target falls from the starting grip to touch in this time (the "
        "grip falls at about its starting value / ramp_s: quasi-static).",
    )
    hold_tolerance_rel: float = param(
        0.20, gt=0.0, le=1.0, doc="Least holding grip: relative tolerance per condition."
    )
    squeeze_object: HandObjectSpec = param(_BY_NAME["sphere"], doc="The rigid sphere.")
    squeeze_depths_mm: tuple[float, ...] = param(
        (40.0, 60.0, 80.0, 100.0, 110.0, 115.0, 120.0),
        unit="mm",
        ge=10.0,
        le=120.0,
        doc="Grasp depths of the squeeze-out sweep (proximal links, distal links, tips).",
    )
    tightenings_rad: tuple[float, ...] = param(
        (0.3, 1.0, 2.5), unit="rad", ge=0.0, le=3.0, doc="Motor travel beyond touch."
    )
    squeeze_frictions: tuple[float, ...] = param(
        (0.3, 0.8), ge=0.1, le=2.0, doc="Friction coefficients of the squeeze-out sweep."
    )
    squeeze_margin: float = param(
        0.1,
        ge=0.0,
        le=0.5,
        doc="Conditions whose utilisation u* lies within this of 1 (the contact angle "
        "within a few degrees of the friction angle) accept any outcome.",
    )
    sensor_tolerance_rel: float = param(
        0.10, gt=0.0, le=1.0, doc="Barometer response: relative tolerance vs the model."
    )
    sensor_step_mm: float = param(
        1.0, unit="mm", gt=0.1, le=5.0, doc="Contact displacement between two probe grasps."
    )
    sensor_across_mm: float = param(
        4.0,
        unit="mm",
        ge=0.0,
        le=9.0,
        doc="Where across the finger (from its centre line) the across-the-row change is "
        "measured (the response is flat on the line itself).",
    )
    timestep_rolls_deg: tuple[float, ...] = param(
        (0.0, 90.0), unit="deg", ge=-180.0, le=180.0, doc="Orientations of the dt law."
    )
    timestep_ramp_factors: tuple[float, ...] = param(
        (0.92, 1.0, 1.08),
        gt=0.1,
        le=10.0,
        doc="The dt law averages ramps of these multiples of ramp_s (a slide's onset is a "
        "stick-slip event, a few percent apart from one ramp to the next).",
    )
    convergence_rel: float = param(
        0.10, gt=0.0, le=1.0, doc="Step halving: change of the least holding grip."
    )
    slip_window_s: float = param(
        0.1, unit="s", gt=0.0, le=1.0, doc="Slip measured over this time after the onset."
    )
    convergence_slip_mm: float = param(
        1.5, unit="mm", gt=0.0, le=20.0, doc="Step halving: change of that slip (or 20%)."
    )

    def __post_init__(self) -> None:
        validate(self)
        sweeps = (
            "rolls_deg",
            "masses_kg",
            "hold_objects",
            "squeeze_depths_mm",
            "tightenings_rad",
            "squeeze_frictions",
            "timestep_rolls_deg",
            "timestep_ramp_factors",
        )
        for name in sweeps:
            if not getattr(self, name):
                raise ConfigError(f"{name} needs at least one value (a law with no condition)")
        if self.squeeze_object.shape != "sphere" or self.squeeze_object.deformable:
            raise ConfigError("squeeze_object must be a rigid sphere (shape: sphere)")

    def quick(self) -> HandPhysicsConfig:
        """One object and mass, fewer squeeze conditions: the whole suite in seconds."""
        return dataclasses.replace(
            self,
            masses_kg=(0.3,),
            hold_objects=(_BY_NAME["cylinder"],),
            squeeze_depths_mm=(40.0, 80.0, 115.0, 120.0),
            tightenings_rad=(0.3, 2.5),
            timestep_rolls_deg=(90.0,),
        )


# ---------------------------------------------------------------------- the law
def _tangents(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents per unit normal (rows)."""
    ref = np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(normal, ref)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(normal, e1)


def friction_utilisation(
    contacts: ObjectContacts, load_n: np.ndarray, iterations: int = 100
) -> float:
    """Least share of the friction cones that balances the load: ``u*`` (see the module
    docstring); inf when no friction forces can balance it (e.g. no contact).

    ``load_n`` is the external force on the object at its centre of mass (its weight and
    any pull). Solved as a minimax problem by Lawson's iteration: weighted least-norm
    friction forces, the weights grown where the cones are most used.
    """
    keep = contacts.normal_force_n > 1e-6
    load = np.asarray(load_n, float)
    if not keep.any():
        return 0.0 if not load.any() else math.inf
    r = contacts.pos_m[keep] - contacts.com_m
    n = contacts.normal[keep]
    fn = contacts.normal_force_n[keep]
    mu, mu_spin = contacts.friction[keep].T
    e1, e2 = _tangents(n)
    k = len(fn)
    # one column per friction component, scaled by its capacity: y = force / capacity
    cols = np.zeros((6, 3 * k))
    for j, (e, cap) in enumerate(((e1, mu * fn), (e2, mu * fn))):
        cols[:3, j::3] = (e * cap[:, None]).T
        cols[3:, j::3] = (np.cross(r, e) * cap[:, None]).T
    cols[3:, 2::3] = (n * (mu_spin * fn)[:, None]).T
    pushed = fn[:, None] * n
    rhs = -np.concatenate([load + pushed.sum(axis=0), np.cross(r, pushed).sum(axis=0)])
    w = np.ones(k)
    best = math.inf
    for _ in range(iterations):
        winv = np.repeat(1.0 / w, 3)
        y = winv * (cols.T @ (np.linalg.pinv((cols * winv) @ cols.T, rcond=1e-9) @ rhs))
        u = np.sqrt((y * y).reshape(k, 3).sum(axis=1))
        best = min(best, float(u.max()))
        w = w * u + 1e-12
        w /= w.sum()
    return best


def _grip_n(contacts: ObjectContacts) -> float:
    """Mean normal force per grasping finger (N) of a contact snapshot."""
    return float(
        np.mean([contacts.normal_force_n[contacts.finger == k].sum() for k in GRASP_FINGERS])
    )


def _normal_push_n(contacts: ObjectContacts) -> float:
    """Net normal force on the object along the approach axis (+: out of the hand)."""
    total = (contacts.normal_force_n[:, None] * contacts.normal).sum(axis=0)
    return float(total @ contacts.hand_rotation[:, 0])


def _contact_angle_deg(contacts: ObjectContacts) -> float:
    """Force-weighted angle of the contact normals from the grasp axis (+: pushing out)."""
    rot = contacts.hand_rotation
    along, across = contacts.normal @ rot[:, 0], np.abs(contacts.normal @ rot[:, 1])
    w = contacts.normal_force_n
    if w.sum() <= 0.0:
        return math.nan
    return float(np.degrees(np.arctan2(along, across)) @ w / w.sum())


# ---------------------------------------------------------------------- probes
def _world(cfg: HandPhysicsConfig, dt_div: int = 1, gravity: bool = True, **changes) -> HandWorld:
    """The world under test for one probe (a finer step, gravity off, other sensors)."""
    base = cfg.world
    physics = dataclasses.replace(
        base.physics,
        timestep_s=base.physics.timestep_s / dt_div,
        gravity_m_s2=base.physics.gravity_m_s2 if gravity else 0.0,
    )
    return HandWorld(dataclasses.replace(base, physics=physics, **changes))


def _movement(roll_deg: float, lift_mm: float = 0.0) -> Movement:
    """Hold at ``roll_deg``; lift by ``lift_mm`` first (off the table) if asked."""
    rows = [[0.0, 0.0, 0.0, 0.0, roll_deg]]
    if lift_mm:
        rows.append([_LIFT_S, 0.0, 0.0, lift_mm, roll_deg])
    return Movement(np.array(rows), f"still@{roll_deg:g}")


def _close(world: HandWorld, targets: np.ndarray | None = None, grip_n: float = _TOUCH_N):
    """Close the grasping fingers (each on its own) until each one's grip exceeds
    ``grip_n`` and stays there once the fingers have settled; the motor targets, or None
    when a finger finds nothing."""
    targets = np.zeros(3) if targets is None else targets.copy()
    for _ in range(int(8.0 / CONTROL_DT_S)):
        grip = world.ground_truth().grip_force_n
        short = [k for k in GRASP_FINGERS if grip[k] <= grip_n]
        if not short:
            _steps(world, _SETTLE_CLOSE_S)
            grip = world.ground_truth().grip_force_n
            short = [k for k in GRASP_FINGERS if grip[k] <= grip_n]
            if not short:
                return targets
        targets[short] += _CLOSE_STEP_RAD
        if targets.max() > 10.0:
            return None
        world.step(HandCommand(motor_position_rad=tuple(targets)))
    return None


def _steps(world: HandWorld, seconds: float, command: HandCommand | None = None) -> None:
    for i in range(int(round(seconds / world.control_dt_s))):
        world.step(command if i == 0 else None)


# ---------------------------------------------------------------------- holding force
@dataclass(frozen=True)
class _Ramp:
    """One holding-force ramp: the grip falls until the object slides."""

    onset_grip_n: float
    predicted_grip_n: float
    textbook_grip_n: float
    utilisation_at_onset: float
    slip_mm: float


def _theil_sen(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Robust straight line: the median of the pairwise slopes (a snapshot caught in a
    contact's flicker does not tilt it)."""
    i, j = np.triu_indices(len(x), 1)
    dx = x[j] - x[i]
    ok = np.abs(dx) > 1e-9
    slope = float(np.median((y[j] - y[i])[ok] / dx[ok]))
    return slope, float(np.median(y - slope * x))


def _predicted_grip(snaps: Sequence[ObjectContacts], grips: Sequence[float], load) -> float:
    """The grip at which the friction cones saturate, from the part of the ramp where the
    object is held at rest: ``1 / u*`` is (nearly) linear in the grip (the friction's
    capacity grows with it, the wedge's push too), so a straight line through the
    snapshots with ``u*`` between :data:`_U_FIT` (a robust fit) extrapolates to ``u* = 1``."""
    idx = list(range(len(snaps) - 1, -1, -_U_EVERY))[::-1]
    u = np.array([friction_utilisation(snaps[i], load) for i in idx])
    g = np.array([grips[i] for i in idx])
    fit = (u >= _U_FIT[0]) & (u <= _U_FIT[1])
    if fit.sum() >= 4:
        slope, intercept = _theil_sen(g[fit], 1.0 / u[fit])
        if slope > 0.0:
            return float((1.0 - intercept) / slope)
    finite = np.isfinite(u) & (u > 0.0)
    return float(np.median(g[finite] * u[finite])) if finite.any() else math.nan


@functools.lru_cache(maxsize=64)
def _holding_ramp(cfg: HandPhysicsConfig, obj: HandObjectSpec, roll: float, dt_div: int) -> _Ramp:
    """Grip the object at ``start_grip_factor`` x the textbook least grip, lift it, then
    let the motor targets fall back to touch over ``ramp_s``: grip and contact snapshot
    per control step until the object slides, and its slip over the window after."""
    world = _world(cfg, dt_div)
    world.reset(seed=cfg.seed, object=obj, movement=_movement(roll, _LIFT_MM))
    mu = max(cfg.world.finger_friction, obj.friction)
    textbook = obj.mass_kg * cfg.world.physics.gravity_m_s2 / (2.0 * mu)
    touch = _close(world)
    start = None if touch is None else _close(world, touch, cfg.start_grip_factor * textbook)
    nan = _Ramp(math.nan, math.nan, textbook, math.nan, math.nan)
    if start is None:
        return nan
    _steps(world, _LIFT_S + _SETTLE_S, HandCommand(play_movement=True))
    load = obj.mass_kg * world.model.opt.gravity
    n = int(round(cfg.ramp_s / CONTROL_DT_S))
    window = int(round(cfg.slip_window_s / CONTROL_DT_S))
    snaps, grips, held, onset, ref = [], [], [], None, None
    for i in range(n + window):
        share = max(0.0, 1.0 - (i + 1) / n)
        world.step(HandCommand(motor_position_rad=tuple(touch + share * (start - touch))))
        truth = world.ground_truth()
        if onset is None:
            if truth.slip_speed_mm_s > cfg.world.slip_label_mm_s or truth.dropped:
                onset = i
            else:
                ref = truth.object_in_hand_mm.copy()
                snaps.append(world.object_contacts())
                grips.append(_grip_n(snaps[-1]))
                held.append(float(np.mean(truth.grip_force_n[list(GRASP_FINGERS)])))
        elif i >= onset + window or truth.dropped:
            break
    if onset is None or onset <= _PRE_ONSET_STEPS:
        return nan
    slip = float(np.linalg.norm(truth.object_in_hand_mm - ref))
    measured = float(np.median(held[-_PRE_ONSET_STEPS:]))
    predicted = _predicted_grip(snaps, grips, load)
    return _Ramp(measured, predicted, textbook, friction_utilisation(snaps[-1], load), slip)


def check_holding_force(cfg: HandPhysicsConfig, progress=print) -> LawCheck:
    """Least holding grip per orientation, object and mass vs the friction law with the
    fingers' contact geometry."""
    rows = []
    for obj in cfg.hold_objects:
        for roll in cfg.rolls_deg:
            for mass in cfg.masses_kg:
                ramp = _holding_ramp(cfg, obj.with_(mass_kg=mass), float(roll), 1)
                err = relative_error(ramp.onset_grip_n, ramp.predicted_grip_n)
                rows.append(
                    Measurement(
                        conditions={
                            "object": obj.name,
                            "roll_deg": float(roll),
                            "mass_kg": float(mass),
                            "textbook mg/(2 mu) N": ramp.textbook_grip_n,
                        },
                        predicted=ramp.predicted_grip_n,
                        measured=ramp.onset_grip_n,
                        error=err,
                        passed=bool(abs(err) <= cfg.hold_tolerance_rel),
                    )
                )
            progress(f"physics: holding force, {obj.name} at roll {roll:g} deg done")
    text = [relative_error(m.measured, m.conditions["textbook mg/(2 mu) N"]) for m in rows]
    worst = max((abs(e) for e in text if math.isfinite(e)), default=math.nan)
    return LawCheck(
        robot="hand",
        law="holding_force",
        title="least holding grip vs the friction law with the contact geometry",
        quantity="least holding grip per finger",
        unit="N",
        criterion=f"within {cfg.hold_tolerance_rel:.0%} of the prediction",
        measurements=tuple(rows),
        passed=all(m.passed for m in rows),
        notes=(
            "Measured: the median grip per finger (averaged over each control step's physics "
            "steps) over the last "
            f"{_PRE_ONSET_STEPS * CONTROL_DT_S * 1e3:.0f} ms before the object slides (speed "
            f"in the hand above {cfg.world.slip_label_mm_s:g} mm/s) as the grip falls over "
            f"{cfg.ramp_s:g} s. Predicted: the grip at which no friction forces within the "
            "contacts' cones can balance the weight and the normal forces any more (the "
            "contact geometry and the normal forces' split from the simulation). The textbook "
            f"law m g / (2 mu), blind to the geometry, is off by up to {worst:.0%}."
        ),
    )


# ---------------------------------------------------------------------- squeeze-out
@functools.lru_cache(maxsize=256)
def _squeeze_trial(cfg: HandPhysicsConfig, depth: float, tightening: float, mu: float):
    """Pinned sphere, gravity off: close to touch, tighten, read the contacts, release.
    Returns (signed utilisation, travel along the approach axis mm, contact angle deg),
    or None when the fingers do not reach the sphere."""
    obj = cfg.squeeze_object.with_(grasp_depth_mm=depth, friction=mu)
    world = _world(cfg, gravity=False, finger_friction=min(mu, cfg.world.finger_friction))
    world.reset(seed=cfg.seed, object=obj, movement=_movement(90.0))
    targets = _close(world)
    if targets is None:
        return None
    targets[list(GRASP_FINGERS)] += tightening
    _steps(
        world,
        0.2 + tightening / cfg.world.finger.max_motor_speed_rad_s,
        HandCommand(motor_position_rad=tuple(targets)),
    )
    contacts = _balanced(world.object_contacts())
    u = friction_utilisation(contacts, np.zeros(3))
    signed = math.copysign(u, _normal_push_n(contacts))
    start = world.ground_truth().object_in_hand_mm[0]
    _steps(world, 0.6, HandCommand(play_movement=True))
    travel = float(world.ground_truth().object_in_hand_mm[0] - start)
    return signed, travel, _contact_angle_deg(contacts)


def _balanced(contacts: ObjectContacts) -> ObjectContacts:
    """The pinned sphere's contacts with both grasping fingers' normal forces scaled to
    their mean: once released, the fingers' compliance evens out any imbalance along the
    grasp axis within a fraction of a millimetre (friction is not needed for that)."""
    fn = contacts.normal_force_n.copy()
    sums = [fn[contacts.finger == k].sum() for k in GRASP_FINGERS]
    mean = float(np.mean(sums))
    for k, total in zip(GRASP_FINGERS, sums, strict=True):
        if total > 0.0:
            fn[contacts.finger == k] *= mean / total
    return dataclasses.replace(contacts, normal_force_n=fn)


def _outcome(value: float, bound: float) -> int:
    return 1 if value > bound else (-1 if value < -bound else 0)


def check_squeeze_out(cfg: HandPhysicsConfig, progress=print) -> LawCheck:
    """Squeezed out / drawn in / held, as the contact geometry says."""
    rows, missed = [], []
    names = {1: "out", -1: "in", 0: "held"}
    for mu in cfg.squeeze_frictions:
        for depth in cfg.squeeze_depths_mm:
            for tight in cfg.tightenings_rad:
                trial = _squeeze_trial(cfg, float(depth), float(tight), float(mu))
                if trial is None:
                    missed.append(f"{depth:g} mm")
                    continue
                signed, travel, angle = trial
                got = _outcome(travel, _HELD_MM)
                marginal = abs(abs(signed) - 1.0) < cfg.squeeze_margin
                want = _outcome(signed, 1.0)
                rows.append(
                    Measurement(
                        conditions={
                            "mu": float(mu),
                            "depth_mm": float(depth),
                            "tightening_rad": float(tight),
                            "contact angle deg": angle,
                            "friction angle deg": math.degrees(math.atan(mu)),
                            "expected": "either" if marginal else names[want],
                            "outcome": names[got],
                        },
                        predicted=signed,
                        measured=travel,
                        error=0.0 if (marginal or got == want) else 1.0,
                        passed=bool(marginal or got == want),
                    )
                )
        progress(f"physics: squeeze-out at mu {mu:g} done")
    return _squeeze_law(cfg, rows, missed)


def _release_bounds(rows: Sequence[Measurement]) -> dict[str, float]:
    """The smallest |u*| at which the sphere moved and the largest at which it held."""
    moved = [abs(m.predicted) for m in rows if m.conditions["outcome"] != "held"]
    held = [abs(m.predicted) for m in rows if m.conditions["outcome"] == "held"]
    return {
        "least |u*| that moved": min(moved, default=math.nan),
        "largest |u*| held": max(held, default=math.nan),
    }


def _squeeze_law(cfg: HandPhysicsConfig, rows: list[Measurement], missed) -> LawCheck:
    outs = [m for m in rows if m.conditions["outcome"] == "out"]
    where = sorted({m.conditions["depth_mm"] for m in outs})
    missed_text = (
        f" The fingers did not reach the sphere at {', '.join(sorted(set(missed)))}."
        if missed
        else ""
    )
    return LawCheck(
        robot="hand",
        law="squeeze_out",
        title="rigid sphere: squeezed out, drawn in or held as the contact geometry says",
        quantity="signed friction utilisation u* (measured: travel along the approach axis, mm)",
        unit="1 (travel mm)",
        criterion=(
            f"out (travel > {_HELD_MM:g} mm) where u* > 1 pushing out, in where u* > 1 "
            f"pushing in, held where u* < 1; |u*| within {cfg.squeeze_margin:g} of 1 "
            "accepts any outcome"
        ),
        measurements=tuple(rows),
        passed=bool(rows) and all(m.passed for m in rows),
        extra={"margin": cfg.squeeze_margin, **_release_bounds(rows)},
        notes=(
            "Gravity off. Predicted from the contacts at the end of the tightening with the "
            "sphere pinned (u* > 1: no friction within the cones balances the normal forces); "
            "then the sphere is released for 0.6 s. The sphere moved from |u*| = "
            f"{_release_bounds(rows)['least |u*| that moved']:.3g} on and held up to "
            f"{_release_bounds(rows)['largest |u*| held']:.3g}. "
            + (
                f"Squeezed out at depths {', '.join(f'{d:g}' for d in where)} mm: a fingertip "
                "grasp, the tips curling under the sphere."
                if where
                else "Never squeezed out in this sweep."
            )
            + missed_text
        ),
    )


# ---------------------------------------------------------------------- barometers
@dataclass(frozen=True)
class _Touch:
    """One pinned probe grasp: finger 0's contact on its proximal link and its readings."""

    along_mm: float
    across_mm: float
    force_n: float
    measured: np.ndarray  # proximal readings per newton, in the world's counts
    model: np.ndarray  # the sensor model's for the same contact


def _probe_sensors(cfg: HandPhysicsConfig) -> BarometerConfig:
    """The world's barometers without gains, noise or lag, at a sensitivity whose integer
    counts resolve a slope (readings are scaled back to the world's counts)."""
    return dataclasses.replace(
        cfg.world.sensors,
        counts_per_n=_PROBE_COUNTS_PER_N,
        gain_spread=0.0,
        noise_counts=0.0,
        full_scale_counts=65535,
        time_constant_s=0.0,
    )


@functools.lru_cache(maxsize=128)
def _touch(cfg: HandPhysicsConfig, depth: float, offset: float) -> _Touch:
    sensors = _probe_sensors(cfg)
    world = _world(
        cfg,
        sensors=sensors,
        faults=FaultConfig(unreliable_distal=False, broken_fingers=()),
        slip_vibration=0.0,
    )
    obj = cfg.squeeze_object.with_(grasp_depth_mm=depth)
    world.reset(seed=cfg.seed, object=obj, movement=_movement(90.0), grasp_offset_mm=offset)
    targets = _close(world)
    if targets is None:
        raise RuntimeError(f"barometer probe: no touch at depth {depth:g} mm")
    targets[list(GRASP_FINGERS)] += 0.3
    _steps(world, 0.15, HandCommand(motor_position_rad=tuple(targets)))
    reads, force, along, across = [], [], [], []
    for _ in range(_PRE_ONSET_STEPS):
        obs = world.step()
        truth = world.ground_truth()
        c = world.object_contacts()
        on = (c.finger == 0) & (c.link == 0)
        local = (c.pos_m[on] - c.palm_m) @ c.hand_rotation * 1e3
        across.append(float(local[:, 2] @ c.normal_force_n[on] / c.normal_force_n[on].sum()))
        reads.append(obs.pressure[0, :N_PROXIMAL].astype(float))
        force.append(truth.grip_force_n[0])
        along.append(truth.contact_along_mm[0])
    f, a, z = float(np.mean(force)), float(np.mean(along)), float(np.mean(across))
    scale = cfg.world.sensors.counts_per_n / _PROBE_COUNTS_PER_N
    row = BarometerRow(sensors, world.config.faults, *_sensor_x(cfg), np.random.default_rng(0))
    model = row.ideal([(0, a, z, 1.0)])[:N_PROXIMAL] * scale
    return _Touch(a, z, f, np.mean(reads, axis=0) * scale / f, model)


def _sensor_x(cfg: HandPhysicsConfig) -> tuple[np.ndarray, np.ndarray]:
    pitch = cfg.world.sensors.pitch_mm
    return proximal_sensor_x_mm(cfg.world.finger, pitch), distal_sensor_x_mm(
        cfg.world.finger, pitch
    )


def _depth_for(cfg: HandPhysicsConfig, along_mm: float) -> float:
    """Grasp depth that puts finger 0's contact at ``along_mm`` on its proximal link
    (secant search; the contact moves about one-to-one with the depth)."""
    d0, d1 = 40.0, 44.0
    a0, a1 = _touch(cfg, d0, 0.0).along_mm, _touch(cfg, d1, 0.0).along_mm
    for _ in range(3):
        d2 = d1 + (along_mm - a1) * (d1 - d0) / (a1 - a0)
        d2 = float(round(min(max(d2, 20.0), 100.0), 2))
        d0, a0, d1, a1 = d1, a1, d2, _touch(cfg, d2, 0.0).along_mm
        if abs(a1 - along_mm) < 0.1:
            break
    return d1


def _rate(a: _Touch, b: _Touch, axis: str) -> tuple[float, float]:
    """Largest change of a reading per newton per mm of contact motion between two probe
    grasps: (measured, model)."""
    step = (b.along_mm - a.along_mm) if axis == "along" else (b.across_mm - a.across_mm)
    return (
        float(np.abs(b.measured - a.measured).max() / abs(step)),
        float(np.abs(b.model - a.model).max() / abs(step)),
    )


def _sensor_site(cfg: HandPhysicsConfig, along_mm: float):
    """Probe grasps at a contact ``along_mm`` on the link: the grasp itself, two a step
    before and after it along the link, two across it (about ``sensor_across_mm``)."""
    depth = _depth_for(cfg, along_mm)
    h = cfg.sensor_step_mm / 2.0
    here = _touch(cfg, depth, 0.0)
    along = _rate(_touch(cfg, depth - h, 0.0), _touch(cfg, depth + h, 0.0), "along")
    z = cfg.sensor_across_mm
    across = _rate(_touch(cfg, depth, z - h), _touch(cfg, depth, z + h), "across")
    return here, along, across


def check_barometer_response(cfg: HandPhysicsConfig, progress=print) -> LawCheck:
    """Reading per newton and its rate of change with motion, on and between sensors."""
    xs = _sensor_x(cfg)[0]
    k = N_PROXIMAL // 2 + 1  # the sensor a default grasp presses on
    sites = {"on sensor": float(xs[k]), "between sensors": float((xs[k] + xs[k + 1]) / 2)}
    rows, values = [], {}
    for where, along in sites.items():
        here, along_rate, across_rate = _sensor_site(cfg, along)
        triples = (
            ("reading per N", (float(here.measured.max()), float(here.model.max()))),
            ("change per N per mm along the row", along_rate),
            ("change per N per mm across the row", across_rate),
        )
        for what, (measured, model) in triples:
            err = relative_error(measured, model)
            values[(where, what)] = measured
            rows.append(
                Measurement(
                    conditions={"where": where, "what": what, "contact_along_mm": here.along_mm},
                    predicted=model,
                    measured=measured,
                    error=err,
                    passed=bool(abs(err) <= cfg.sensor_tolerance_rel),
                )
            )
        progress(f"physics: barometer response {where} done")
    return LawCheck(
        robot="hand",
        law="barometer_response",
        title="barometer response on and between sensors vs the sensor model",
        quantity="response",
        unit="counts/N (per mm for changes)",
        criterion=f"within {cfg.sensor_tolerance_rel:.0%} of the sensor model",
        measurements=tuple(rows),
        passed=all(m.passed for m in rows),
        notes=_barometer_verdict(cfg, values),
        extra={f"{w}: {q}": v for (w, q), v in values.items()},
    )


def _barometer_verdict(cfg: HandPhysicsConfig, v: dict) -> str:
    """Whether the paper's explanation (slow detection between sensors) follows."""

    def ratio(what: str) -> float:
        return v[("between sensors", what)] / v[("on sensor", what)]

    force, along, across = (
        ratio("reading per N"),
        ratio("change per N per mm along the row"),
        ratio("change per N per mm across the row"),
    )
    return (
        "Measured with the sphere pinned (a single contact point) and noise-free sensors; "
        f"changes between two grasps {cfg.sensor_step_mm:g} mm apart, across the row about "
        f"{cfg.sensor_across_mm:g} mm off the centre line. A contact between two sensors "
        f"reads {force:.2f} x what it reads on one, so a change of the contact force shows "
        f"{force:.2f} x as strongly; a motion across the row changes the reading {across:.2f} x "
        f"as fast; a motion along the row changes it {along:.1f} x as fast (a sensor's response "
        "is flat at its peak and steepest between sensors). The paper's explanation of slow "
        "detection between sensors follows for force changes and slips across the finger "
        + ("and " if along < 1.0 else "but not ")
        + "for slips along it."
    )


# ---------------------------------------------------------------------- timestep
def _mean_ramp(cfg: HandPhysicsConfig, obj: HandObjectSpec, roll: float, div: int) -> _Ramp:
    """The holding-force ramp repeated at slightly different ramp durations (the onset of
    a slide is a stick-slip event, a few percent apart from one ramp to the next), averaged."""
    ramps = [
        _holding_ramp(dataclasses.replace(cfg, ramp_s=cfg.ramp_s * f), obj, roll, div)
        for f in cfg.timestep_ramp_factors
    ]
    return _Ramp(
        *(float(np.mean(v)) for v in zip(*(dataclasses.astuple(r) for r in ramps), strict=True))
    )


def check_timestep(cfg: HandPhysicsConfig, progress=print) -> LawCheck:
    """The least holding grip, its prediction and the slip after the onset at dt and dt/2."""
    obj = cfg.hold_objects[0].with_(mass_kg=float(np.median(cfg.masses_kg)))
    rows = []
    dt_ms = cfg.world.physics.timestep_s * 1e3
    for roll in cfg.timestep_rolls_deg:
        ref, half = (_mean_ramp(cfg, obj, float(roll), div) for div in (1, 2))
        base = {"object": obj.name, "roll_deg": float(roll), "dt_ms": dt_ms}
        for what, a, b in (
            ("least holding grip N", ref.onset_grip_n, half.onset_grip_n),
            ("predicted least grip N", ref.predicted_grip_n, half.predicted_grip_n),
        ):
            err = relative_error(b, a)
            rows.append(
                Measurement(
                    conditions={**base, "what": what},
                    predicted=a,
                    measured=b,
                    error=err,
                    passed=bool(abs(err) <= cfg.convergence_rel),
                )
            )
        slip_err = half.slip_mm - ref.slip_mm
        rows.append(
            Measurement(
                conditions={**base, "what": f"slip mm in {cfg.slip_window_s:g} s after onset"},
                predicted=ref.slip_mm,
                measured=half.slip_mm,
                error=slip_err,
                passed=bool(abs(slip_err) <= max(cfg.convergence_slip_mm, 0.2 * ref.slip_mm)),
            )
        )
        progress(f"physics: timestep at roll {roll:g} deg done")
    return LawCheck(
        robot="hand",
        law="timestep",
        title="timestep convergence of the holding grip and the slip (dt vs dt / 2)",
        quantity="value at dt (measured: at dt / 2)",
        unit="N (grip), mm (slip)",
        criterion=(
            f"grips within {cfg.convergence_rel:.0%}; slip within "
            f"{cfg.convergence_slip_mm:g} mm or 20%"
        ),
        measurements=tuple(rows),
        passed=all(m.passed for m in rows),
        notes=(
            f"The holding-force ramp of the {obj.name} ({obj.mass_kg:g} kg), "
            f"{len(cfg.timestep_ramp_factors)} ramps of slightly different durations averaged, run "
            f"at the world's step ({dt_ms:g} ms) and at half of it; deviation: relative for "
            "the grips, mm for the slip."
        ),
    )


CHECKS: dict[str, Callable[..., LawCheck]] = {
    "holding_force": check_holding_force,
    "squeeze_out": check_squeeze_out,
    "barometer_response": check_barometer_response,
    "timestep": check_timestep,
}


# ---------------------------------------------------------------------- plots
def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, out_dir: Path, check: LawCheck) -> str:
    fig.suptitle(check.title, fontsize=8)
    fig.tight_layout()
    name = f"hand_{check.law}.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def _plot_holding(check: LawCheck, out_dir: Path) -> str:
    plt = _figure()
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    ms = check.measurements
    pred = np.array([m.predicted for m in ms])
    meas = np.array([m.measured for m in ms])
    text = np.array([m.conditions["textbook mg/(2 mu) N"] for m in ms])
    rolls = sorted({m.conditions["roll_deg"] for m in ms})
    objects = sorted({m.conditions["object"] for m in ms})
    finite = np.isfinite(pred) & np.isfinite(meas)
    hi = float(np.nanmax(np.concatenate([pred[finite], meas[finite], text]))) * 1.1
    ax.plot([0, hi], [0, hi], "k--", lw=0.8, label="prediction")
    ax.fill_between([0, hi], [0, hi * 0.8], [0, hi * 1.2], color="0.9", label="tolerance")
    for roll, color in zip(rolls, ("tab:blue", "tab:orange", "tab:green", "tab:red"), strict=False):
        for obj, marker in zip(objects, "os^D", strict=False):
            sel = [
                i
                for i, m in enumerate(ms)
                if m.conditions["roll_deg"] == roll and m.conditions["object"] == obj
            ]
            ax.scatter(
                pred[sel], meas[sel], c=color, marker=marker, s=22, label=f"{obj}, roll {roll:g}"
            )
            ax.scatter(
                text[sel],
                meas[sel],
                facecolors="none",
                edgecolors=color,
                marker=marker,
                s=22,
                lw=0.6,
            )
    ax.set_xlabel("predicted least grip, N (hollow: textbook m g / (2 mu))")
    ax.set_ylabel("measured least grip, N")
    ax.legend(fontsize=6)
    return _save(plt, fig, out_dir, check)


def _plot_squeeze(check: LawCheck, out_dir: Path) -> str:
    plt = _figure()
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    for m in check.measurements:
        color = {"out": "tab:red", "in": "tab:blue", "held": "tab:green"}[m.conditions["outcome"]]
        marker = "o" if m.passed else "x"
        travel = float(np.clip(m.measured, -60.0, 60.0))
        ax.scatter(m.predicted, travel, c=color, marker=marker, s=20, zorder=3)
    margin = float(check.extra.get("margin", 0.0))
    for x in (-1.0, 1.0):
        ax.axvline(x, color="k", ls="--", lw=0.8, zorder=1)
        ax.axvspan(x - margin, x + margin, color="0.93", zorder=0)
    ax.axhspan(-_HELD_MM, _HELD_MM, color="0.85", zorder=0)
    ax.set_xlabel("signed friction utilisation u* (+: normals push out)")
    ax.set_ylabel("travel along the approach axis, mm (clipped at 60)")
    for label, color in (("out", "tab:red"), ("in", "tab:blue"), ("held", "tab:green")):
        ax.scatter([], [], c=color, s=20, label=label)
    ax.legend(fontsize=7)
    return _save(plt, fig, out_dir, check)


def _plot_barometer(check: LawCheck, out_dir: Path) -> str:
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    labels = [f"{m.conditions['where']}\n{m.conditions['what']}" for m in check.measurements]
    x = np.arange(len(labels))
    ax.bar(x - 0.2, [m.predicted for m in check.measurements], 0.4, label="sensor model")
    ax.bar(x + 0.2, [m.measured for m in check.measurements], 0.4, label="measured in the world")
    ax.set_xticks(x, labels, rotation=60, fontsize=6, ha="right")
    ax.set_yscale("log")
    ax.set_ylabel(check.unit)
    ax.legend(fontsize=7)
    return _save(plt, fig, out_dir, check)


def _plot_timestep(check: LawCheck, out_dir: Path) -> str:
    plt = _figure()
    fig, ax = plt.subplots(figsize=(5.2, 3.8))
    labels = [
        f"roll {m.conditions['roll_deg']:g}\n{m.conditions['what']}" for m in check.measurements
    ]
    x = np.arange(len(labels))
    ax.bar(x - 0.2, [m.predicted for m in check.measurements], 0.4, label="dt")
    ax.bar(x + 0.2, [m.measured for m in check.measurements], 0.4, label="dt / 2")
    ax.set_xticks(x, labels, rotation=45, fontsize=6, ha="right")
    ax.legend(fontsize=7)
    return _save(plt, fig, out_dir, check)


_PLOTS = {
    "holding_force": _plot_holding,
    "squeeze_out": _plot_squeeze,
    "barometer_response": _plot_barometer,
    "timestep": _plot_timestep,
}


def run_hand_physics(
    cfg: HandPhysicsConfig,
    out_dir: Path,
    progress: Callable[[str], None] = print,
    laws: Sequence[str] | None = None,
) -> list[LawCheck]:
    """Measure every law (or those named in ``laws``: keys of :data:`CHECKS`), write one
    plot per law into ``out_dir`` and return the checks (robot ``"hand"``)."""
    unknown = sorted(set(laws or ()) - set(CHECKS))
    if unknown:
        raise ConfigError(f"unknown hand law {unknown[0]!r}; allowed: {', '.join(CHECKS)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    checks = []
    for name in laws or CHECKS:
        check = CHECKS[name](cfg, progress)
        checks.append(dataclasses.replace(check, plot=_PLOTS[name](check, out_dir)))
    return checks
