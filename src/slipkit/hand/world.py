"""The hand world of paper 001: a Reflex TakkTile-class underactuated hand on an arm.

Hand frame
----------
x: the approach direction (palm normal, from the palm towards the finger tips);
y: the grasp axis (finger 0 sits at +y, the thumb, finger 2, at -y, they close towards
each other); z: the finger width direction (finger 1 sits next to finger 0 at -z).

Each finger has a proximal and a distal link on hinges about z, driven by ONE motor
through a tendon that wraps both joints (equal moment arms). Return springs open the
joints; the distal spring is preloaded so the distal link curls only once the proximal
link is blocked (underactuation). Fingers 0 and 1 sit on the pre-shape joint, which
turns them about x (their angle to each other). As in the paper, grasps use fingers 0
and 2; finger 1 exists, stays open and has the broken sensors.

Orientation
-----------
The arm replays a movement file of timed waypoints (``t_s, x_mm, y_mm, z_mm, roll_deg``,
see :mod:`slipkit.hand.movement`). ``roll_deg`` turns the hand about its grasp axis: 0 =
fingers point down; 90 = fingers horizontal, finger width vertical.

Sensors (see :mod:`slipkit.hand.sensors.barometer`): 9 integer barometers per finger, motor
load (tendon tension, N), motor position (rad) and the proximal joint encoder (rad) per
finger. Each link carries a MuJoCo touch sensor whose history holds its normal force on
every physics step of a control period; the barometers see the link's contact points of the
period's last physics step at the period's average normal force (read once per control
step). Ground truth: the object's pose and slip relative to the hand, grip forces (the same
period averages), the load the grip must carry, a deformable object's compression, and
:meth:`HandWorld.object_contacts` (points, normals and normal forces, for the physics
suite). ``docs/physics/hand.md`` has the measured laws and speed.

Deformable objects (``HandObjectSpec.youngs_modulus_kpa > 0``) use the reduced model of
:mod:`slipkit.hand.deformable`: each side of the grasp touches its own sprung skin (the
fingers get per-side collision bits), and a compressed curved skin reaches the barometers as
a patch.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.faults import FaultLayer, FaultSpec
from slipkit.core.mjcf import fmt
from slipkit.core.world import MujocoWorld
from slipkit.hand.deformable import (
    MINUS_BIT,
    PLUS_BIT,
    SKIN_NAMES,
    patch_half_length_mm,
    reduced_object_geoms,
)
from slipkit.hand.interface import (
    CONTROL_DT_S,
    GRASP_FINGERS,
    N_DISTAL,
    N_FINGERS,
    N_PROXIMAL,
    N_SENSORS,
    HandCommand,
    HandGroundTruth,
    HandObservation,
)
from slipkit.hand.movement import Movement, lift_hold_carry
from slipkit.hand.objects import HandObjectSpec, resolve_mesh_file
from slipkit.hand.sensors.barometer import (
    BarometerConfig,
    BarometerHand,
    BarometerRow,
    DrawBlocks,
    FaultConfig,
    links_response,
)

__all__ = [
    "FingerConfig",
    "HandMujocoConfig",
    "ObjectContacts",
    "DisturbanceConfig",
    "PULL_PROFILES",
    "HandWorldConfig",
    "HandWorld",
    "build_hand_mjcf",
]

_FINGER_Y_M = 0.04
_FINGER1_Z_M = -0.045
_LINK_HALF_THICK_M = 0.006
_LINK_HALF_WIDTH_M = 0.01
#: the per-link touch sensor's site reaches this far beyond the link's surface
_TOUCH_MARGIN_M = 0.003
#: a sensor position far from every contact (pads a distal link's table of 4 to 5)
_FAR_MM = 1e4
#: stick-slip fluctuations smaller than this (counts, std) are not drawn
_VIBRATION_FLOOR_COUNTS = 0.01
#: a skin's contact patch as 7 points along the link (relative positions, elliptic weights)
_PATCH_POINTS = np.linspace(-1.0, 1.0, 9)[1:-1]
_PATCH_WEIGHTS = np.sqrt(1.0 - _PATCH_POINTS**2) / np.sqrt(1.0 - _PATCH_POINTS**2).sum()
_PATCH_CENTRE = (_PATCH_POINTS == 0.0).astype(float)


@dataclass(frozen=True)
class FingerConfig:
    """Link geometry, tendon, springs and the motor's position servo (one for every finger)."""

    proximal_length_mm: float = param(62.0, unit="mm", ge=30.0, le=120.0, doc="Proximal link.")
    distal_length_mm: float = param(46.0, unit="mm", ge=20.0, le=100.0, doc="Distal link.")
    pulley_radius_mm: float = param(
        8.0, unit="mm", ge=2.0, le=30.0, doc="Tendon moment arm at both joints."
    )
    spool_radius_mm: float = param(
        5.0, unit="mm", ge=1.0, le=30.0, doc="Motor spool: tendon travel per motor radian."
    )
    proximal_spring_nm_rad: float = param(
        0.05, unit="N m/rad", ge=0.0, le=5.0, doc="Return spring of the proximal joint."
    )
    distal_spring_nm_rad: float = param(
        0.25, unit="N m/rad", ge=0.0, le=5.0, doc="Return spring of the distal joint."
    )
    distal_preload_rad: float = param(
        1.2,
        unit="rad",
        ge=0.0,
        le=3.0,
        doc="Distal spring preload: the distal link curls once the tendon torque exceeds "
        "spring x preload, i.e. after the proximal link is blocked.",
    )
    servo_stiffness_n_m: float = param(
        10000.0,
        unit="N/m",
        ge=100.0,
        le=1e6,
        doc="Motor position servo, as tendon tension per metre of tendon position error.",
    )
    servo_damping_n_s_m: float = param(40.0, unit="N s/m", ge=0.0, le=1e4, doc="Servo damping.")
    max_tension_n: float = param(
        150.0, unit="N", gt=0.0, le=1000.0, doc="Motor torque limit as tendon tension."
    )
    max_motor_speed_rad_s: float = param(
        6.0, unit="rad/s", gt=0.0, le=100.0, doc="Motor speed limit (reference rate)."
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class HandMujocoConfig:
    """MuJoCo settings (the elliptic cone with a high impratio makes a firm grasp hold)."""

    timestep_s: float = param(0.001, unit="s", ge=0.0002, le=0.004, doc="Physics step.")
    control_dt_s: float = param(
        CONTROL_DT_S,
        unit="s",
        ge=0.001,
        le=0.02,
        doc="Control and sensor period (250 Hz, the paper's sampling rate).",
    )
    impratio: float = param(100.0, ge=1.0, le=10000.0, doc="Friction-to-normal impedance ratio.")
    iterations: int = param(50, ge=5, le=1000, doc="Solver iterations.")
    noslip_iterations: int = param(
        0,
        ge=0,
        le=100,
        doc="MuJoCo's noslip post-solver (hard friction, no soft-constraint creep); 0 = off.",
    )
    gravity_m_s2: float = param(
        9.81,
        unit="m/s^2",
        ge=0.0,
        le=30.0,
        doc="Gravity (0: off, as the physics suite's squeeze-out law measures the contact "
        "geometry alone).",
    )

    def __post_init__(self) -> None:
        validate(self)
        n = self.control_dt_s / self.timestep_s
        if abs(n - round(n)) > 1e-9:
            raise ConfigError(
                f"physics.timestep_s = {self.timestep_s:g} must divide control_dt_s = "
                f"{self.control_dt_s:g}"
            )


PULL_PROFILES = ("ramp", "step", "impulse", "sinusoid")


@dataclass(frozen=True)
class DisturbanceConfig:
    """External disturbances: gravity (always) and a pull, a force profile on the object.

    Profiles, from ``pull_start_s`` (time since the movement started), for
    ``pull_duration_s``: ``ramp`` rises at ``pull_rate_n_s`` to ``pull_max_n`` and stays;
    ``step`` jumps to ``pull_max_n``; ``impulse`` is ``pull_max_n`` for ``pull_duration_s``
    (a knock); ``sinusoid`` swings between 0 and ``pull_max_n`` at ``pull_frequency_hz``
    (a periodic tug). After ``pull_duration_s`` the pull is off."""

    pull_start_s: float = param(
        2.2, unit="s", ge=0.0, le=60.0, doc="Pull start, from the start of the movement."
    )
    pull_rate_n_s: float = param(4.0, unit="N/s", ge=0.0, le=200.0, doc="Pull ramp rate.")
    pull_max_n: float = param(
        3.0, unit="N", ge=0.0, le=100.0, doc="Peak pull force (a ramp's end, a step's height)."
    )
    pull_direction: tuple[float, ...] = param(
        (0.0, 0.0, -1.0),
        ge=-1.0,
        le=1.0,
        doc="Pull direction in the world (x, y, z), normalised: default down, someone "
        "pulling the object out of the hand against the grip.",
    )
    pull_profile: str = param(
        "ramp", choices=PULL_PROFILES, doc="Force profile: ramp, step, impulse or sinusoid."
    )
    pull_duration_s: float = param(
        60.0,
        unit="s",
        gt=0.0,
        le=60.0,
        doc="How long the pull lasts (an impulse's length; the others end after it).",
    )
    pull_frequency_hz: float = param(1.0, unit="Hz", gt=0.0, le=50.0, doc="A sinusoid's frequency.")

    def __post_init__(self) -> None:
        validate(self)
        if len(self.pull_direction) != 3 or not any(self.pull_direction):
            raise ConfigError("disturbance.pull_direction must be 3 values, not all 0")

    def force_n(self, t_s: np.ndarray) -> np.ndarray:
        """The pull's magnitude (N) at times ``t_s`` since the movement started."""
        t = np.asarray(t_s, float) - self.pull_start_s
        on = (t >= 0.0) & (t < self.pull_duration_s)
        peak = self.pull_max_n
        if self.pull_profile == "ramp":
            f = np.minimum(peak, self.pull_rate_n_s * np.maximum(t, 0.0))
        elif self.pull_profile == "sinusoid":
            f = peak * 0.5 * (1.0 - np.cos(2.0 * np.pi * self.pull_frequency_hz * t))
        else:  # step, impulse: the force at once
            f = np.full_like(t, peak)
        return np.where(on, f, 0.0)

    @property
    def rise_rate_n_s(self) -> float:
        """The fastest rise of the pull (N/s; a step or impulse: one physics step, inf)."""
        if self.pull_profile == "ramp":
            return self.pull_rate_n_s
        if self.pull_profile == "sinusoid":
            return math.pi * self.pull_frequency_hz * self.pull_max_n
        return math.inf


@dataclass(frozen=True)
class HandWorldConfig:
    """Everything that defines a hand world."""

    object: HandObjectSpec = param(HandObjectSpec(), doc="The grasped object.")
    finger: FingerConfig = param(FingerConfig())
    physics: HandMujocoConfig = param(HandMujocoConfig())
    sensors: BarometerConfig = param(BarometerConfig())
    faults: FaultConfig = param(FaultConfig())
    disturbance: DisturbanceConfig = param(DisturbanceConfig())
    finger_friction: float = param(
        0.3,
        ge=0.1,
        le=2.0,
        doc="Finger rubber friction; MuJoCo uses the larger of the finger's and the object's.",
    )
    slip_vibration: float = param(
        0.08,
        ge=0.0,
        le=1.0,
        doc="Stick-slip vibration of sliding rubber seen by the barometers: std of the "
        "pressure fluctuation as a share of the local load at full sliding speed "
        "(the physical basis of vibration/FFT slip detection). An assumption: 0 = none.",
    )
    vibration_speed_mm_s: float = param(
        5.0,
        unit="mm/s",
        gt=0.0,
        le=500.0,
        doc="Sliding speed at which the vibration reaches half its full amplitude.",
    )
    slip_label_mm_s: float = param(
        5.0,
        unit="mm/s",
        gt=0.0,
        le=100.0,
        doc="True slip label: object speed in the hand above this.",
    )
    encoder_noise_rad: float = param(
        0.002,
        unit="rad",
        ge=0.0,
        le=0.1,
        doc="Read noise (std) of the proximal joint encoders (the Reflex hand has one per "
        "finger; 0.002 rad is about a 12-bit magnetic encoder).",
    )
    drop_distance_mm: float = param(
        25.0,
        unit="mm",
        gt=1.0,
        le=200.0,
        doc="Object further than this from its grasped position in the hand = lost.",
    )
    injected_faults: tuple[FaultSpec, ...] = param(
        (),
        doc="Sensor and command faults (slipkit.core.faults) on top of the paper's faulty "
        "hardware (faults): groups are the fingers 0, 1, 2; applied to each observation's "
        "pressures as delivered and to each command as sent.",
    )

    def __post_init__(self) -> None:
        validate(self)
        for i, f in enumerate(self.injected_faults):
            if f.group >= N_FINGERS:
                raise ConfigError(
                    f"injected_faults[{i}].group = {f.group} is out of range: allowed -1 (every "
                    f"finger) or a finger 0..{N_FINGERS - 1}"
                )


# ---------------------------------------------------------------------- model


def proximal_sensor_x_mm(cfg: FingerConfig, pitch_mm: float) -> np.ndarray:
    c = cfg.proximal_length_mm / 2
    return c + pitch_mm * (np.arange(N_PROXIMAL) - (N_PROXIMAL - 1) / 2)


def distal_sensor_x_mm(cfg: FingerConfig, pitch_mm: float) -> np.ndarray:
    c = cfg.distal_length_mm / 2
    return c + pitch_mm * (np.arange(N_DISTAL) - (N_DISTAL - 1) / 2)


def _object_geoms(obj: HandObjectSpec, contact: str) -> str:
    mass = obj.mass_kg
    rgba = 'rgba=".2 .5 .9 1"'
    hx, hy, hz = obj.width_mm * 5e-4, obj.height_mm * 5e-4, obj.length_mm * 5e-4
    if obj.shape in ("cylinder", "sphere", "box"):
        size = {
            "cylinder": [obj.diameter_mm * 5e-4, obj.length_mm * 5e-4],
            "sphere": [obj.diameter_mm * 5e-4],
            "box": [hx, hy, hz],
        }[obj.shape]
        if not obj.deformable:
            return f'<geom name="object" type="{obj.shape}" size="{fmt(size)}" mass="{mass:.6g}" contype="13" conaffinity="14" {contact} {rgba}/>'
        # reduced deformable model: a rigid core (palm, table) and two sprung skins (fingers)
        return reduced_object_geoms(
            obj.shape, size, obj.grasp_size_mm * 5e-4, obj.youngs_modulus_kpa * 1e3, mass, contact
        )
    if obj.shape == "compound":
        return _compound_geoms(obj, contact, rgba)
    if obj.shape == "mesh":
        return (
            f'<geom name="object" type="mesh" mesh="object_mesh" mass="{mass:.6g}" '
            f'contype="13" conaffinity="14" {contact} {rgba}/>'
        )
    # brick: main box plus 2 x 4 (square) studs on the +y face (the face finger 0 grips)
    stud_h = obj.stud_mm * 1e-3
    stud_r = 1.2 * stud_h
    body_mass = mass * 0.9
    stud_mass = mass * 0.1 / 8
    geoms = [
        f'<geom name="object" type="box" size="{fmt([hx, hy, hz])}" mass="{body_mass:.6g}" contype="13" conaffinity="14" {contact} {rgba}/>'
    ]
    for i, sx in enumerate((-0.5, 0.5)):
        for j, sz in enumerate((-0.75, -0.25, 0.25, 0.75)):
            pos = (sx * hx, hy + stud_h / 2, sz * hz)
            geoms.append(
                f'<geom name="stud{i}{j}" type="box" size="{fmt([stud_r, stud_h / 2, stud_r])}" '
                f'pos="{fmt(pos)}" mass="{stud_mass:.6g}" contype="13" conaffinity="14" '
                f'{contact} rgba=".9 .2 .2 1"/>'
            )
    return "\n        ".join(geoms)


def _compound_geoms(obj: HandObjectSpec, contact: str, rgba: str) -> str:
    """A compound object's parts as geoms of the object body (the first named ``object``),
    the object's mass shared by their ``mass_share``."""
    total = sum(p.mass_share for p in obj.parts)
    geoms = []
    for i, part in enumerate(obj.parts):
        half = part.half_extent_mm * 1e-3
        size = {"box": half, "cylinder": half[[0, 2]], "sphere": half[:1]}[part.shape]
        name = "object" if i == 0 else f"object_part{i}"
        pos = np.asarray(part.pos_mm, float) * 1e-3
        geoms.append(
            f'<geom name="{name}" type="{part.shape}" size="{fmt(size)}" pos="{fmt(pos)}" '
            f'mass="{obj.mass_kg * part.mass_share / total:.6g}" contype="13" '
            f'conaffinity="14" {contact} {rgba}/>'
        )
    return "\n        ".join(geoms)


def _object_assets(obj: HandObjectSpec) -> str:
    """The ``<asset>`` section a mesh object needs (MuJoCo's own STL/OBJ loader)."""
    if obj.shape != "mesh":
        return ""
    path = resolve_mesh_file(obj.mesh_file)
    s = obj.mesh_scale * 1e-3
    return f'  <asset>\n    <mesh name="object_mesh" file="{path}" scale="{s:.6g} {s:.6g} {s:.6g}"/>\n  </asset>'


def build_hand_mjcf(config: HandWorldConfig, obj: HandObjectSpec) -> str:
    """MJCF text for one hand world with object ``obj`` (generated from parameters)."""
    f, ph = config.finger, config.physics
    lp, ld = f.proximal_length_mm * 1e-3, f.distal_length_mm * 1e-3
    r = f.pulley_radius_mm * 1e-3
    mu = max(config.finger_friction, obj.friction)
    contact = (
        f'condim="4" friction="{mu:.6g} 0.003 0.0001" solref="{obj.contact_timeconst_s:.6g} 1"'
    )
    ht, hw = _LINK_HALF_THICK_M, _LINK_HALF_WIDTH_M
    sm = _TOUCH_MARGIN_M
    # a deformable object: each side's fingers touch only that side's skin
    link_bits = (
        [f'contype="{b}" conaffinity="0"' for b in (PLUS_BIT, PLUS_BIT, MINUS_BIT)]
        if obj.deformable
        else ['contype="2" conaffinity="1"'] * N_FINGERS
    )
    fingers = []
    # finger 0 at +y (curls towards -y), finger 1 beside it at -z, thumb (2) at -y.
    for k, (y, z, sign) in enumerate(
        ((_FINGER_Y_M, 0.0, -1), (_FINGER_Y_M, _FINGER1_Z_M, -1), (-_FINGER_Y_M, 0.0, 1))
    ):
        axis = f"0 0 {sign}"
        pre = (
            f'<joint name="preshape{k}" type="hinge" axis="1 0 0" range="{-1.6 if k == 1 else 0:g} {0 if k == 1 else 1.6:g}" damping="0.5" armature="0.001"/>'
            if k < 2
            else ""
        )
        fingers.append(
            f"""
      <body name="base{k}" pos="0 {y:.6g} {z:.6g}">
        {pre}
        <geom type="cylinder" size="0.008 0.011" contype="0" conaffinity="0" mass="0.02" rgba=".3 .3 .3 1"/>
        <body name="prox{k}">
          <joint name="prox{k}" type="hinge" axis="{axis}" range="-0.05 1.9" stiffness="{f.proximal_spring_nm_rad:.6g}"
                 springref="0" damping="0.004" armature="0.0002"/>
          <geom name="prox{k}" type="box" size="{fmt([lp / 2, ht, hw])}" pos="{lp / 2:.6g} 0 0"
                mass="0.03" {link_bits[k]} {contact} rgba=".15 .15 .15 1"/>
          <site name="touch{k}0" type="box" size="{fmt([lp / 2 + sm, ht + sm, hw + sm])}" pos="{lp / 2:.6g} 0 0" group="4" rgba="0 0 0 0"/>
          <body name="dist{k}" pos="{lp:.6g} 0 0">
            <joint name="dist{k}" type="hinge" axis="{axis}" range="0 1.6" stiffness="{f.distal_spring_nm_rad:.6g}"
                   springref="{-f.distal_preload_rad:.6g}" damping="0.003" armature="0.0002"/>
            <geom name="dist{k}" type="box" size="{fmt([ld / 2, ht, hw])}" pos="{ld / 2:.6g} 0 0"
                  mass="0.02" {link_bits[k]} {contact} rgba=".25 .25 .25 1"/>
            <site name="touch{k}1" type="box" size="{fmt([ld / 2 + sm, ht + sm, hw + sm])}" pos="{ld / 2:.6g} 0 0" group="4" rgba="0 0 0 0"/>
          </body>
        </body>
      </body>"""
        )
    tendons = "\n".join(
        f"""    <fixed name="tendon{k}">
      <joint joint="prox{k}" coef="{r:.6g}"/>
      <joint joint="dist{k}" coef="{r:.6g}"/>
    </fixed>"""
        for k in range(N_FINGERS)
    )
    kp, kd = f.servo_stiffness_n_m, f.servo_damping_n_s_m
    actuators = "\n".join(
        f'    <general name="motor{k}" tendon="tendon{k}" gainprm="{kp:.6g}" biastype="affine" '
        f'biasprm="0 {-kp:.6g} {-kd:.6g}" ctrlrange="0 0.06" forcerange="0 {f.max_tension_n:.6g}"/>'
        for k in range(N_FINGERS)
    )
    preshape_act = (
        '    <position name="preshape" joint="preshape0" kp="20" kv="0.5" ctrlrange="0 1.6"/>'
    )
    # MuJoCo-native per-link normal force on every physics step, the last n_sub kept in
    # the sensor's history (the control period's average)
    n_sub = int(round(ph.control_dt_s / ph.timestep_s))
    touch = "\n".join(
        f'    <touch name="touch{k}{link}" site="touch{k}{link}" nsample="{n_sub}" interp="zoh"/>'
        for k in range(N_FINGERS)
        for link in (0, 1)
    )
    excludes = "\n".join(
        f'    <exclude body1="palm" body2="{b}{k}"/>'
        for k in range(N_FINGERS)
        for b in ("base", "prox")
    )
    return f"""
<mujoco model="slipkit_hand">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{ph.timestep_s:.6g}" gravity="0 0 {-ph.gravity_m_s2:.6g}" cone="elliptic" impratio="{ph.impratio:.6g}"
          iterations="{ph.iterations}" noslip_iterations="{ph.noslip_iterations}"
          integrator="implicitfast" solver="Newton"/>
{_object_assets(obj)}
  <worldbody>
    <light pos="0 -1 2" dir="0 1 -1"/>
    <body name="arm" pos="0 0 1">
      <joint name="arm_x" type="slide" axis="1 0 0" armature="10000"/>
      <joint name="arm_y" type="slide" axis="0 1 0" armature="10000"/>
      <joint name="arm_z" type="slide" axis="0 0 1" armature="10000"/>
      <joint name="arm_roll" type="hinge" axis="0 -1 0" armature="10000"/>
      <body name="palm" quat="0.70710678 0 0.70710678 0">
        <geom name="palm" type="box" size="0.02 0.055 0.045" pos="-0.02 0 0" mass="0.6"
              contype="4" conaffinity="4" {contact} rgba=".3 .3 .35 1"/>
        <site name="hand" size="0.003"/>{"".join(fingers)}
      </body>
    </body>
    <body name="table" pos="0 0 -1">
      <geom name="table" type="box" size="0.3 0.3 0.01" pos="0 0 -0.01" contype="8" conaffinity="8"
            friction="0.5 0.003 0.0001" rgba=".6 .5 .4 1"/>
    </body>
    <body name="object" pos="0 0 0.5">
      <freejoint name="object"/>
        {_object_geoms(obj, contact)}
    </body>
  </worldbody>
  <contact>
{excludes}
    <exclude body1="base0" body2="prox0"/>
    <exclude body1="base1" body2="prox1"/>
    <exclude body1="base2" body2="prox2"/>
  </contact>
  <tendon>
{tendons}
  </tendon>
  <equality>
    <joint joint1="preshape1" joint2="preshape0" polycoef="0 -1 0 0 0"/>
  </equality>
  <actuator>
{actuators}
{preshape_act}
  </actuator>
  <sensor>
{touch}
  </sensor>
</mujoco>
"""


def _touch_history(m: mujoco.MjModel) -> np.ndarray:
    """Per link code: where its touch sensor's last values sit in ``data.history`` (two
    bookkeeping entries, then the sample times, then the values)."""
    rows = []
    for k in range(N_FINGERS):
        for link in (0, 1):
            sid = m.sensor(f"touch{k}{link}").id
            n = int(m.sensor_history[sid, 0])
            rows.append(m.sensor_historyadr[sid] + 2 + n + np.arange(n))
    return np.array(rows)


def _pair_code(link_geom: np.ndarray, obj_geoms: np.ndarray, ngeom: int) -> np.ndarray:
    """Per geom pair: the link code when one is a finger link and the other the object."""
    code = np.full((ngeom, ngeom), -1, dtype=np.int64)
    code[np.ix_(link_geom, obj_geoms)] = np.arange(len(link_geom))[:, None]
    return np.maximum(code, code.T)


@dataclass(frozen=True)
class _HandIds:
    """Ids and addresses of one compiled hand world (read once per compilation)."""

    n_sub: int
    palm: int
    obj_body: int
    table: int
    #: qpos address of each skin of a deformable object (+y, -y); empty when rigid
    skin_q: list[int]
    #: geom id -> skin index (0: +y, 1: -y)
    skin_geoms: dict[int, int]
    #: per geom: its skin index (-1: not a skin); per skin index: its qpos address
    geom_skin: np.ndarray
    skin_qpos: np.ndarray
    obj_geoms: set[int]
    radius_mm: float
    q_prox: np.ndarray
    #: per geom: 2 * finger + link for finger links, -2 for the object, -1 otherwise
    geom_code: np.ndarray
    #: per geom pair: the link code when one is a finger link and the other the object
    pair_code: np.ndarray
    #: per link code (2 * finger + link): its geom, and (sensing side as the sign of the
    #: link's local y, half length mm)
    link_geom: np.ndarray
    link_side: np.ndarray
    #: sensor positions along each link (proximal, distal), mm
    sensor_x_mm: tuple[np.ndarray, np.ndarray]
    #: per link code: its sensors' positions (a distal link's missing fifth far away), and
    #: where each finger's 9 sensors sit in the flattened links x 5 table
    link_sensor_x_mm: np.ndarray
    sensor_index: np.ndarray
    act_preshape: int
    tendon: np.ndarray
    #: first of the 6 per-link touch sensors (normal force, link code order) in sensordata
    touch_adr: int
    #: per touch sensor: where its last n_sub values sit in the history buffer
    touch_history: np.ndarray
    #: the motor reference's largest change per physics step (tendon m)
    motor_step_m: float
    #: unit direction of the pull disturbance (world)
    pull_direction: np.ndarray
    q_obj: int
    v_obj: int
    q_preshape: int

    @classmethod
    def read(cls, m: mujoco.MjModel, obj: HandObjectSpec, config: HandWorldConfig) -> _HandIds:
        obj_body = m.body("object").id
        obj_bodies = {obj_body}
        skin_q: list[int] = []
        skin_geoms: dict[int, int] = {}
        if obj.deformable:
            for j, name in enumerate(SKIN_NAMES):
                obj_bodies.add(m.body(name).id)
                skin_q.append(int(m.joint(name).qposadr[0]))
                skin_geoms[m.geom(name).id] = j
        obj_geoms = {i for i in range(m.ngeom) if int(m.geom_bodyid[i]) in obj_bodies}
        geom_skin = np.full(m.ngeom, -1, dtype=np.int64)
        for gid, j in skin_geoms.items():
            geom_skin[gid] = j
        link_geom = np.array(
            [m.geom(f"{part}{k}").id for k in range(N_FINGERS) for part in ("prox", "dist")]
        )
        geom_code = np.full(m.ngeom, -1, dtype=np.int64)
        geom_code[link_geom] = np.arange(2 * N_FINGERS)
        for gid in obj_geoms:
            geom_code[gid] = -2
        arm_q = [int(m.joint(n).qposadr[0]) for n in ("arm_x", "arm_y", "arm_z", "arm_roll")]
        assert arm_q == [0, 1, 2, 3], "arm joints must come first"
        assert [m.actuator(f"motor{k}").id for k in range(N_FINGERS)] == [0, 1, 2]
        touch = [m.sensor(f"touch{k}{link}").adr[0] for k in range(N_FINGERS) for link in (0, 1)]
        assert touch == list(range(touch[0], touch[0] + 2 * N_FINGERS))
        f, pitch = config.finger, config.sensors.pitch_mm
        pull = np.asarray(config.disturbance.pull_direction, float)
        px, dx = proximal_sensor_x_mm(f, pitch), distal_sensor_x_mm(f, pitch)
        return cls(
            n_sub=int(round(config.physics.control_dt_s / m.opt.timestep)),
            palm=m.body("palm").id,
            obj_body=obj_body,
            table=m.body("table").id,
            skin_q=skin_q,
            skin_geoms=skin_geoms,
            geom_skin=geom_skin,
            skin_qpos=np.array(skin_q or [0], dtype=np.int64),
            obj_geoms=obj_geoms,
            radius_mm=obj.diameter_mm / 2,
            q_prox=np.array([m.joint(f"prox{k}").qposadr[0] for k in range(N_FINGERS)]),
            geom_code=geom_code,
            pair_code=_pair_code(link_geom, np.flatnonzero(geom_code == -2), m.ngeom),
            link_geom=link_geom,
            link_side=np.column_stack(
                [
                    np.repeat([-1.0, -1.0, 1.0], 2),
                    np.tile([f.proximal_length_mm / 2, f.distal_length_mm / 2], N_FINGERS),
                ]
            ),
            sensor_x_mm=(px, dx),
            link_sensor_x_mm=np.tile(
                np.stack([px, np.append(dx, [_FAR_MM] * (N_PROXIMAL - N_DISTAL))]),
                (N_FINGERS, 1),
            ),
            sensor_index=np.array(
                [
                    [2 * k * N_PROXIMAL + i for i in range(N_PROXIMAL)]
                    + [(2 * k + 1) * N_PROXIMAL + i for i in range(N_DISTAL)]
                    for k in range(N_FINGERS)
                ]
            ),
            act_preshape=m.actuator("preshape").id,
            tendon=np.array([m.tendon(f"tendon{k}").id for k in range(N_FINGERS)]),
            touch_adr=int(touch[0]),
            touch_history=_touch_history(m),
            motor_step_m=f.max_motor_speed_rad_s * f.spool_radius_mm * 1e-3 * m.opt.timestep,
            pull_direction=pull / np.linalg.norm(pull),
            q_obj=int(m.joint("object").qposadr[0]),
            v_obj=int(m.joint("object").dofadr[0]),
            q_preshape=int(m.joint("preshape0").qposadr[0]),
        )


@dataclass(frozen=True)
class ObjectContacts:
    """The object's contacts at the last physics step (ground truth, world frame): for the
    physics suite's friction laws, never for control.

    finger / link: which link (link 0 proximal, 1 distal; -1 for the palm or the table);
    pos_m: contact points;
    normal: unit normals pointing into the object; normal_force_n: the solver's normal
    forces; friction: each contact's (sliding, torsional m) coefficients; com_m: the
    object's centre of mass; mass_kg: its mass (all bodies of a deformable object);
    hand_rotation / palm_m: the palm's axes in the world (columns: approach x, grasp y,
    width z) and its origin (the palm's face, between the fingers' bases).
    """

    finger: np.ndarray
    link: np.ndarray
    pos_m: np.ndarray
    normal: np.ndarray
    normal_force_n: np.ndarray
    friction: np.ndarray
    com_m: np.ndarray
    mass_kg: float
    hand_rotation: np.ndarray
    palm_m: np.ndarray


class _ArmTrack:
    """The replayed movement sampled on the physics-step grid from the start of the
    replay (computed once per episode): the arm's joint positions and velocities at step
    ``i``; after the last waypoint the arm stays there."""

    def __init__(self, movement: Movement, dt_s: float, n_sub: int) -> None:
        steps = int(math.ceil(movement.duration_s / dt_s)) + n_sub + 1
        pos, roll, vel, rate = movement.poses(np.arange(steps) * dt_s)
        self.q = np.column_stack([pos, roll])
        self.v = np.column_stack([vel, rate])
        self._moving = np.any(self.v != 0.0, axis=1)

    def rows(self, i0: int, n: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """Joint positions and velocities of steps ``i0 .. i0 + n - 1``, and whether the
        arm moves during them."""
        last = len(self.q) - 1
        if i0 + n > last:
            i0 = min(i0, last)
            idx = np.minimum(np.arange(i0, i0 + n), last)
            return self.q[idx], self.v[idx], bool(self._moving[idx].any())
        return self.q[i0 : i0 + n], self.v[i0 : i0 + n], bool(self._moving[i0 : i0 + n].any())

    def rest(self, n: int) -> tuple[np.ndarray, np.ndarray, bool]:
        """The start pose held for ``n`` steps (before the replay)."""
        return np.repeat(self.q[:1], n, axis=0), np.zeros((n, 4)), False

    def pose(self, i: int) -> tuple[np.ndarray, float, np.ndarray, float]:
        """(position m, roll rad, velocity m/s, roll rate rad/s) at step ``i``."""
        i = min(i, len(self.q) - 1)
        q, v = self.q[i], self.v[i]
        return q[:3], float(q[3]), v[:3], float(v[3])

    def moving(self, i: int) -> bool:
        """Whether the arm moves at step ``i``."""
        return bool(self._moving[min(i, len(self.q) - 1)])


def _no_points() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return (np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0))


@dataclass
class _HandEpisode:
    """What one episode changes as it runs (set by :meth:`HandWorld.reset`)."""

    rng: np.random.Generator
    #: the encoders' own noise stream
    enc_rng: np.random.Generator
    pull_on: bool
    sensors: BarometerHand
    #: episode start, MuJoCo time (s)
    time0: float
    #: object position in the hand when the movement starts (mm)
    ref_in_hand: np.ndarray
    prev_in_hand: np.ndarray
    #: the movement on the physics-step grid, and the physics steps replayed so far
    arm: _ArmTrack
    #: standard normals of the stick-slip vibration (from rng) and the encoders (enc_rng)
    vibration_draws: DrawBlocks
    encoder_draws: DrawBlocks
    play_steps: int = 0
    #: tendon reference and target (m)
    motor_ref: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_FINGERS))
    motor_target: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_FINGERS))
    preshape_target: float = 0.0
    playing: bool = False
    released: bool = False
    slip_speed: float = 0.0
    pull_n: float = 0.0
    #: per link code: normal force averaged over the control step's physics steps, and at
    #: its last physics step (N)
    link_force: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2 * N_FINGERS))
    last_force: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2 * N_FINGERS))
    #: the last physics step's sensing-side contact points: (link code, along mm,
    #: across mm, force N)
    points: tuple = dataclasses.field(default_factory=_no_points)
    #: per link code: the barometers' response per newton of the link's latest contacts
    unit_response: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((2 * N_FINGERS, N_PROXIMAL))
    )
    grip: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_FINGERS))


class HandWorld(MujocoWorld[HandObservation, HandCommand, HandGroundTruth]):
    """The simulated hand world. See the module docstring for frames and orientation.

    Example:
        >>> world = HandWorld()
        >>> obs = world.reset(seed=0, movement=lift_hold_carry(roll_deg=45))
        >>> obs = world.step(HandCommand(motor_position_rad=(2.0, 0.0, 2.0)))
    """

    def __init__(self, config: HandWorldConfig | None = None, **overrides: Any) -> None:
        config = config or HandWorldConfig()
        if overrides:
            config = dataclasses.replace(config, **overrides)
        super().__init__(config.drop_distance_mm)
        self.config = config
        self.control_dt_s = config.physics.control_dt_s
        self.object: HandObjectSpec = config.object
        self.movement: Movement = lift_hold_carry(0.0)
        self._ids: _HandIds | None = None
        self._ep: _HandEpisode | None = None
        self._faults = self._fault_layer(None)
        self._delayed: list[tuple[float, HandCommand]] = []

    def _fault_layer(self, seed: int | None) -> FaultLayer:
        cfg = self.config
        shape = (N_FINGERS, N_SENSORS)
        full = cfg.sensors.full_scale_counts
        return FaultLayer(cfg.injected_faults, "pressure", shape, full, seed)

    # ------------------------------------------------------------------ building
    def _build_xml(self, key: HandObjectSpec) -> str:
        return build_hand_mjcf(self.config, key)

    def _on_compiled(self) -> None:
        self._ids = _HandIds.read(self._model, self._model_key, self.config)
        self._set_pin_joint("object")

    # ------------------------------------------------------------------ episode
    def reset(
        self,
        seed: int | None = None,
        movement: Movement | None = None,
        pull: bool = False,
        **conditions: Any,
    ) -> HandObservation:
        """Open hand, object held in place between the fingers; first observation.

        Args:
            seed: seeds the sensors' gains, faults and noise of this episode.
            movement: the arm's recorded movement (default: :func:`lift_hold_carry` at 0 deg).
            pull: add the pull disturbance (a force ramp on the object, see the config).
            conditions: ``object=HandObjectSpec(...)`` replaces the configured object;
                ``grasp_offset_mm=z`` places it ``z`` mm off the fingers' centre line across
                their width (an off-centre grasp; default 0).
        """
        unknown = sorted(set(conditions) - {"object", "grasp_offset_mm"})
        if unknown:
            raise ConfigError(
                f"reset() got unknown condition {unknown[0]!r}; allowed: object, grasp_offset_mm"
            )
        offset = conditions.get("grasp_offset_mm", 0.0)
        if not (isinstance(offset, (int, float)) and math.isfinite(offset) and abs(offset) <= 40):
            raise ConfigError(f"grasp_offset_mm = {offset!r} is out of range: allowed [-40, 40] mm")
        cfg = self.config
        rng = np.random.default_rng(seed)
        # own stream for the encoders (spawning does not advance the sensors' stream)
        enc_rng = rng.spawn(1)[0]
        obj = conditions.get("object", cfg.object)
        self.object = obj
        self.movement = movement or lift_hold_carry(0.0)
        self._ensure_model(obj)
        px, dx = self._ids.sensor_x_mm
        rows = [
            BarometerRow(
                cfg.sensors, cfg.faults, px, dx, rng, broken=k in cfg.faults.broken_fingers
            )
            for k in range(N_FINGERS)
        ]
        self._place_object(obj, float(offset))
        ref = self._object_in_hand()
        self._ep = _HandEpisode(
            rng=rng,
            enc_rng=enc_rng,
            pull_on=bool(pull),
            sensors=BarometerHand(rows),
            time0=self._data.time,
            ref_in_hand=ref,
            prev_in_hand=ref.copy(),
            arm=_ArmTrack(self.movement, self._model.opt.timestep, self._ids.n_sub),
            vibration_draws=DrawBlocks(rng, (N_FINGERS, N_SENSORS)),
            encoder_draws=DrawBlocks(enc_rng, (N_FINGERS,)),
        )
        self.drop.reset()
        self._faults = self._fault_layer(seed)
        self._delayed = []
        return self._faults.observe(self._observe())

    def _place_object(self, obj: HandObjectSpec, offset_mm: float = 0.0) -> None:
        """Arm at its start pose, the object between the fingers at the grasp depth, pinned
        there, and the table just below it."""
        m, d, ids = self._model, self._data, self._ids
        self._set_arm(0.0)
        mujoco.mj_kinematics(m, d)
        r_hand = d.xmat[ids.palm].reshape(3, 3)
        offset = np.array([obj.grasp_depth_mm, 0.0, offset_mm]) * 1e-3
        centre = d.xpos[ids.palm] + r_hand @ offset
        d.qpos[ids.q_obj : ids.q_obj + 3] = centre
        d.qpos[ids.q_obj + 3 : ids.q_obj + 7] = d.xquat[ids.palm]
        self._capture_pin()
        mujoco.mj_kinematics(m, d)
        m.body_pos[ids.table] = (0.0, 0.0, self._object_lowest_z() - 0.0002)
        mujoco.mj_forward(m, d)

    # ------------------------------------------------------------------ stepping
    def step(self, command: HandCommand | None = None) -> HandObservation:
        if command is not None:
            if not isinstance(command, HandCommand):
                raise TypeError(f"command must be a HandCommand, got {type(command).__name__}")
            t = self._data.time - self._ep.time0
            command, extra_s = self._faults.command(t, command)
            if command is not None:
                self._delayed.append((t + extra_s, command))
        while self._delayed and self._delayed[0][0] <= self._data.time - self._ep.time0 + 1e-12:
            self._apply_command(self._delayed.pop(0)[1])
        self._advance()
        return self._faults.observe(self._observe())

    def _apply_command(self, command: HandCommand) -> None:
        ep = self._ep
        if command.motor_position_rad is not None:
            ep.motor_target = (
                np.asarray(command.motor_position_rad, float)
                * self.config.finger.spool_radius_mm
                * 1e-3
            )
        if command.preshape_rad is not None:
            ep.preshape_target = float(command.preshape_rad)
        if command.play_movement and not ep.playing:
            ep.playing = True
            ep.released = True
            ep.ref_in_hand = self._object_in_hand()
            ep.prev_in_hand = ep.ref_in_hand.copy()

    def _set_arm(self, t: float) -> None:
        pos, roll, vel, rate = self.movement.pose(t)
        d = self._data
        d.qpos[0:3] = pos
        d.qpos[3] = roll
        d.qvel[0:3] = vel
        d.qvel[3] = rate

    def _advance(self) -> None:
        """One control period: the motor references ramp at the motor's speed limit and
        the arm follows its movement on every physics step; the touch sensors' per-link
        normal forces of every step are averaged over the period, the contact points are
        read once, at its last step."""
        ep, ids = self._ep, self._ids
        m, d = self._model, self._data
        n = ids.n_sub
        d.ctrl[ids.act_preshape] = ep.preshape_target
        refs = None
        if not np.array_equal(ep.motor_ref, ep.motor_target):
            reach = ids.motor_step_m * np.arange(1, n + 1)[:, None]
            refs = ep.motor_ref + np.clip(ep.motor_target - ep.motor_ref, -reach, reach)
            ep.motor_ref = refs[-1].copy()
        d.ctrl[0:N_FINGERS] = ep.motor_ref
        i0 = ep.play_steps if ep.playing else 0
        arm_q, arm_v, moving = ep.arm.rows(i0, n) if ep.playing else ep.arm.rest(n)
        d.qpos[0:4], d.qvel[0:4] = arm_q[0], arm_v[0]
        pulls = self._pulls(i0, n)
        pinned = not ep.released
        if refs is None and not moving and pulls is None and not pinned:
            mujoco.mj_step(m, d, n)  # the common case: nothing to prescribe between steps
        else:
            qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
            for k in range(n):
                if refs is not None:
                    ctrl[0:N_FINGERS] = refs[k]
                if moving:
                    qpos[0:4], qvel[0:4] = arm_q[k], arm_v[k]
                if pinned:
                    self._pin()
                if pulls is not None:
                    d.xfrc_applied[ids.obj_body, :3] = pulls[k]
                mujoco.mj_step(m, d)
            if pinned:
                self._pin()
        if ep.playing:
            ep.play_steps += n
        # the touch sensors' history holds their values of the period's n physics steps
        ep.link_force = np.add.reduce(d.history[ids.touch_history], axis=1) / n
        ep.last_force = d.sensordata[ids.touch_adr : ids.touch_adr + 2 * N_FINGERS].copy()
        ep.grip = ep.link_force.reshape(N_FINGERS, 2).sum(axis=1)
        ep.points = self._contact_points()

    def _pulls(self, i0: int, n: int) -> np.ndarray | None:
        """The pull's force vector on every physics step of the period (None: no pull)."""
        ep, dist = self._ep, self.config.disturbance
        dt = self._model.opt.timestep
        end_s = dist.pull_start_s + dist.pull_duration_s
        if not (
            ep.pull_on
            and ep.playing
            and (i0 + n - 1) * dt >= dist.pull_start_s
            and (i0 - 1) * dt < end_s
        ):
            if ep.pull_n:
                ep.pull_n = 0.0
                self._data.xfrc_applied[self._ids.obj_body, :3] = 0.0
            return None
        pull = dist.force_n((i0 + np.arange(n)) * dt)
        ep.pull_n = float(pull[-1])
        return pull[:, None] * self._ids.pull_direction

    def _contact_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The object-finger contacts of the last physics step on the links' sensing sides:
        (link code, along mm from the link's joint, across mm, normal force N); a
        deformable skin's contact is spread over the patch it is pressed flat on."""
        ids, d = self._ids, self._data
        ncon = d.ncon
        if ncon == 0:
            return _no_points()
        con = d.contact
        geoms = con.geom
        codes = ids.pair_code[geoms[:, 0], geoms[:, 1]]
        pos, adr = con.pos, con.efc_address
        if codes.min() < 0:  # some contact is not an object-link one (palm, table)
            sel = np.flatnonzero(codes >= 0)
            if sel.size == 0:
                return _no_points()
            codes, geoms, pos, adr = codes[sel], geoms[sel], pos[sel], adr[sel]
        link_geom = ids.link_geom[codes]
        rel = (pos - d.geom_xpos[link_geom]) * 1e3
        local = np.matmul(rel[:, None, :], d.geom_xmat[link_geom].reshape(-1, 3, 3))[:, 0, :]
        # the link's back carries no sensor: its contacts weigh 0
        side = ids.link_side[codes]
        fn = d.efc_force[adr] * (local[:, 1] * side[:, 0] >= 0.0)
        pts = (codes, local[:, 0] + side[:, 1], local[:, 2], fn)
        if ids.skin_geoms:
            other = np.where(ids.geom_code[geoms[:, 0]] == -2, geoms[:, 0], geoms[:, 1])
            pts = self._patches(other, *pts)
        return pts

    def _patches(self, obj_geom, codes, along, across, force):
        """Each contact on a compressed soft curved skin spread over the patch it is
        pressed flat on (an elliptic load along the link, 7 points; a contact on a flat
        face or a barely compressed skin stays one point, the others' weights 0)."""
        ids = self._ids
        skin = ids.geom_skin[obj_geom]
        comp = np.where(skin >= 0, self._data.qpos[ids.skin_qpos[skin]] * 1e3, 0.0)
        half = patch_half_length_mm(self.object.shape, ids.radius_mm, comp)
        spread = half >= 0.5
        if not spread.any():
            return codes, along, across, force
        s = _PATCH_POINTS
        weights = np.where(spread[:, None], _PATCH_WEIGHTS, _PATCH_CENTRE)
        n = len(s)
        return (
            np.repeat(codes, n),
            (along[:, None] + s[None, :] * (half * spread)[:, None]).reshape(-1),
            np.repeat(across, n),
            (force[:, None] * weights).reshape(-1),
        )

    # ------------------------------------------------------------------ reading
    def _object_lowest_z(self) -> float:
        """World height of the object's lowest point (corners of its geoms' boxes; exact
        for every shape here, since the hand only turns about one horizontal axis)."""
        m, d = self._model, self._data
        low = math.inf
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        for g in self._ids.obj_geoms:
            centre, half = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
            corners = centre + signs * half
            world = d.geom_xpos[g] + corners @ d.geom_xmat[g].reshape(3, 3).T
            if int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_SPHERE):
                world = d.geom_xpos[g][None, :] - np.array([[0.0, 0.0, m.geom_size[g, 0]]])
            low = min(low, float(world[:, 2].min()))
        return low

    def _object_in_hand(self) -> np.ndarray:
        ids = self._ids
        d = self._data
        r = d.xmat[ids.palm].reshape(3, 3)
        return (d.xpos[ids.obj_body] - d.xpos[ids.palm]) @ r * 1e3

    def _barometer_ideal(self) -> tuple[np.ndarray, np.ndarray]:
        """Ideal barometer values (fingers x sensors) over the control period (each link's
        latest contact pattern at its period-average normal force) and at its last physics
        step (the instantaneous pattern the stick-slip vibration modulates)."""
        ep, ids = self._ep, self._ids
        last = links_response(self.config.sensors, ids.link_sensor_x_mm, *ep.points)
        last_force = ep.last_force
        touched = last_force > 0.0
        ep.unit_response[touched] = last[touched] / last_force[touched, None]
        frame = ep.unit_response * ep.link_force[:, None]
        return frame.reshape(-1)[ids.sensor_index], last.reshape(-1)[ids.sensor_index]

    def _observe(self) -> HandObservation:
        ep, ids = self._ep, self._ids
        d, cfg, rng = self._data, self.config, ep.rng
        dt = cfg.physics.control_dt_s
        p = self._object_in_hand()
        ep.slip_speed = math.dist(p, ep.prev_in_hand) / dt
        ep.prev_in_hand = p
        vib = cfg.slip_vibration * ep.slip_speed / (ep.slip_speed + cfg.vibration_speed_mm_s)
        ideal, last = self._barometer_ideal()
        if vib * float(last.max()) > _VIBRATION_FLOOR_COUNTS:
            # stick-slip of sliding rubber: each sensor's load fluctuates in proportion
            ideal = np.maximum(ideal + last * vib * ep.vibration_draws.next(), 0.0)
        pressure = ep.sensors.read(ideal, rng, dt)
        spool = cfg.finger.spool_radius_mm * 1e-3
        load = np.maximum(d.actuator_force[0:N_FINGERS], 0.0)
        prox = d.qpos[ids.q_prox] + cfg.encoder_noise_rad * ep.encoder_draws.next()
        i = ep.play_steps if ep.playing else 0
        pos, roll, _vel, _rate = ep.arm.pose(i)
        self._update_truth(p)
        return HandObservation(
            time_s=round(d.time - ep.time0, 9),
            pressure=pressure,
            motor_load_n=load,
            motor_position_rad=d.ten_length[ids.tendon] / spool,
            preshape_rad=float(d.qpos[ids.q_preshape]),
            arm_position_m=pos.copy(),
            arm_roll_deg=math.degrees(roll),
            arm_moving=ep.arm.moving(i),
            playing=ep.playing,
            proximal_angle_rad=prox,
        )

    def _update_truth(self, p: np.ndarray) -> None:
        ep = self._ep
        if not ep.released:
            return
        touching = not min(ep.grip[k] for k in GRASP_FINGERS) < 0.01
        slid_mm = math.dist(p, ep.ref_in_hand)
        self.drop.update(touching, slid_mm, self.config.physics.control_dt_s)

    def tangential_load_n(self) -> float:
        """Load the grip must carry by friction: weight and pull, across the grasp axis."""
        d = self._data
        load = (
            self.object.mass_kg * self._model.opt.gravity
            + self._ep.pull_n * self._ids.pull_direction
        )
        grasp_axis = d.xmat[self._ids.palm].reshape(3, 3)[:, 1]
        tangential = load - (load @ grasp_axis) * grasp_axis
        return float(np.linalg.norm(tangential))

    def object_contacts(self) -> ObjectContacts:
        """The object's contacts of the last physics step (see :class:`ObjectContacts`)."""
        m, d, ids = self._model, self._data, self._ids
        ncon = d.ncon
        con = d.contact
        geoms = con.geom[:ncon]
        code1, code2 = ids.geom_code[geoms[:, 0]], ids.geom_code[geoms[:, 1]]
        obj_second = (code2 == -2) & (code1 != -2)
        sel = np.flatnonzero(obj_second | ((code1 == -2) & (code2 != -2)))
        codes = np.where(obj_second[sel], code1[sel], code2[sel])
        sign = np.where(obj_second[sel], 1.0, -1.0)
        bodies = sorted({int(m.geom_bodyid[g]) for g in ids.obj_geoms})
        mass = m.body_mass[bodies]
        com = (d.xipos[bodies] * mass[:, None]).sum(axis=0) / mass.sum()
        return ObjectContacts(
            finger=np.where(codes >= 0, codes // 2, -1),
            link=np.where(codes >= 0, codes % 2, -1),
            pos_m=con.pos[sel].copy(),
            normal=con.frame[sel, :3] * sign[:, None],
            normal_force_n=d.efc_force[con.efc_address[sel]].copy(),
            friction=con.friction[sel][:, [0, 2]].copy(),
            com_m=com,
            mass_kg=float(mass.sum()),
            hand_rotation=d.xmat[ids.palm].reshape(3, 3).copy(),
            palm_m=d.xpos[ids.palm].copy(),
        )

    def _contact_location(self) -> tuple[np.ndarray, np.ndarray]:
        """Force-weighted position of each finger's proximal contact along the link (mm)
        at the last physics step, and its distance to the nearest proximal sensor (NaN
        without contact)."""
        codes, along, _across, force = self._ep.points
        prox = codes % 2 == 0
        total = np.bincount(codes[prox] // 2, weights=force[prox], minlength=N_FINGERS)
        moment = np.bincount(codes[prox] // 2, weights=(force * along)[prox], minlength=N_FINGERS)
        with np.errstate(invalid="ignore", divide="ignore"):
            at = np.where(total > 0.0, moment / total, np.nan)
        xs = self._ids.sensor_x_mm[0]
        dist = np.abs(at[:, None] - xs[None, :]).min(axis=1)
        return at, dist

    def ground_truth(self) -> HandGroundTruth:
        ep = self._ep
        p = ep.prev_in_hand
        slip = float(np.linalg.norm(p - ep.ref_in_hand))
        along, to_sensor = self._contact_location()
        return HandGroundTruth(
            time_s=round(self._data.time - ep.time0, 9),
            object_in_hand_mm=p.copy(),
            slip_mm=slip,
            slip_speed_mm_s=ep.slip_speed,
            slipping=ep.released and ep.slip_speed > self.config.slip_label_mm_s,
            grip_force_n=ep.grip.copy(),
            tangential_load_n=self.tangential_load_n(),
            pull_n=ep.pull_n,
            in_contact=bool(ep.grip[list(GRASP_FINGERS)].min() > 0.01),
            dropped=self.drop.dropped,
            contact_along_mm=along,
            contact_to_sensor_mm=to_sensor,
            compression_mm=np.array([float(self._data.qpos[q]) * 1e3 for q in self._ids.skin_q])
            if self._ids.skin_q
            else np.zeros(2),
        )
