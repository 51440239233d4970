"""The pivot world of paper 000: a Robotiq 2F-85-class gripper with 4x7 tactile pads,
hanging from a commanded end-effector, holding an elongated object off its centre of mass.

Frames and angles
-----------------
World: z up, gravity -z. The grasp axis is world y (the fingers close along y), so the
object turns in the x-z plane. The tool frame (TCP, between the pads) has x pointing out
of the fingers (approach), y along the grasp axis, z "up" when ``a = 0``.

* ``a`` (``ee_angle_deg``): the end-effector's rotation about the grasp axis with respect
  to the ground, positive from +z towards +x.
* ``theta`` (``angle_deg``): the object's angle with respect to the floor, measured the
  same way: the direction from the grasp point to the centre of mass, from straight up.
  ``theta = 0``: centre of mass above the grasp; ``90``: pointing out of the fingers;
  ``180``: hanging below. The paper's demonstrations start at 10 deg and end past 180.

The model is generated from the dataclass configs below (no hand-edited XML per variant).
"""

from __future__ import annotations

import collections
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
from slipkit.pivot.interface import (
    CLOSING_MAX,
    CLOSING_OPEN,
    CONTROL_DT_S,
    N_PADS,
    TAXEL_COLS,
    TAXEL_ROWS,
    PivotCommand,
    PivotGroundTruth,
    PivotObservation,
)
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.sensors.accelerometer import accel_angle_deg, unwrap_deg
from slipkit.pivot.sensors.tactile import (
    DynamicSensor,
    DynamicSensorConfig,
    TaxelArray,
    TaxelArrayConfig,
    TaxelArrays,
)

__all__ = [
    "GripperConfig",
    "PadConfig",
    "ArmConfig",
    "PhysicsConfig",
    "RandomizationConfig",
    "PivotWorldConfig",
    "PivotWorld",
    "build_mjcf",
]

_PAD_THICKNESS_M = 0.004
_FINGER_MASS_KG = 0.05
#: the skin's sensing plane lies this far in front of the pad face: the crown's contact
#: barely penetrates, so the skin reads the object's footprint as this depth (m)
_SKIN_DEPTH_M = 0.0005
#: torque capacity of a Hertzian pressure patch of radius a: 3 pi / 16 * mu * a * N
_HERTZ_SPIN = 3.0 * math.pi / 16.0
#: smallest normal force (N) used for the patch law (a first contact has a patch)
_PATCH_MIN_FORCE_N = 0.05


@dataclass(frozen=True)
class GripperConfig:
    """Robotiq 2F-85-class gripper: closing value ``g`` in 0..255 (0 = open)."""

    stroke_mm: float = param(85.0, unit="mm", ge=20.0, le=200.0, doc="Opening at g = 0.")
    speed_min_mm_s: float = param(
        20.0, unit="mm/s", gt=0.0, le=500.0, doc="Finger speed at speed = 0."
    )
    speed_max_mm_s: float = param(
        150.0, unit="mm/s", gt=0.0, le=1000.0, doc="Finger speed at speed = 255."
    )
    force_min_n: float = param(20.0, unit="N", gt=0.0, le=500.0, doc="Force limit at force = 0.")
    force_max_n: float = param(
        235.0, unit="N", gt=0.0, le=1000.0, doc="Force limit at force = 255."
    )
    servo_stiffness_n_m: float = param(
        2000.0,
        unit="N/m",
        ge=100.0,
        le=100000.0,
        doc="Compliant position servo on the finger tendon: grip force per metre of "
        "closing beyond contact. A stiff servo (~20000) drops the object when opened slightly.",
    )
    servo_damping_n_s_m: float = param(30.0, unit="N s/m", ge=0.0, le=5000.0, doc="Servo damping.")
    command_latency_s: float = param(
        0.008,
        unit="s",
        ge=0.0,
        le=0.2,
        doc="Delay from sending a command to the servo acting on it.",
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.speed_max_mm_s < self.speed_min_mm_s:
            raise ConfigError("gripper.speed_max_mm_s must be >= gripper.speed_min_mm_s")
        if self.force_max_n < self.force_min_n:
            raise ConfigError("gripper.force_max_n must be >= gripper.force_min_n")

    @property
    def mm_per_count(self) -> float:
        return self.stroke_mm / CLOSING_MAX


@dataclass(frozen=True)
class PadConfig:
    """The finger pads: a compliant rubber skin, modelled as one soft-finger contact per pad.

    Each pad meets the object in one contact at the pad's centre (the pad surface is a
    shallow crown of ``crown_radius_mm``), with MuJoCo's elliptic friction cone over the
    sliding force, the spin torque and the rolling torques. That cone is the elliptic limit
    surface of a soft finger (Howe and Cutkosky 1996; Xydas and Kao 1999):
    ``(f_t / (mu N))^2 + (tau / (mu_s N))^2 <= 1``. The skin's contact patch grows with the
    normal force as in Hertz contact, ``a = patch_radius_mm * (N / patch_ref_force_n) **
    patch_exponent``, so the torque a pad can hold, ``mu_s N = 3 pi / 16 * mu * a * N``
    (Hertzian pressure), grows as ``N ** (1 + patch_exponent)``; the patch also limits how
    far the pressure centre can move, so the rolling coefficient is ``a``. The coefficients
    follow the pad's normal force on every physics step. The noslip solver
    (``physics.noslip_iterations``) makes the friction hard: no creep below the limit, and
    results independent of the physics step.

    While the object slides, the rubber adds a load-proportional viscous resistance
    (the Coulomb + viscous friction model): a spin torque ``spin_damping * N * omega`` and a
    sliding force ``slide_damping * N * v`` per pad. 0 gives pure Coulomb friction.
    """

    crown_radius_mm: float = param(
        60.0, unit="mm", ge=10.0, le=1000.0, doc="Radius of the pad's crowned contact surface."
    )
    patch_radius_mm: float = param(
        4.0,
        unit="mm",
        gt=0.0,
        le=20.0,
        doc="Contact patch radius at patch_ref_force_n (a 20x35 mm rubber skin on a flat bar).",
    )
    patch_ref_force_n: float = param(
        10.0, unit="N", gt=0.0, le=200.0, doc="Normal force at which the patch has patch_radius_mm."
    )
    patch_exponent: float = param(
        1.0 / 3.0,
        ge=0.0,
        le=1.0,
        doc="Patch growth a ~ N^x: 1/3 for Hertz contact (elastic skin), 0 for a fixed patch.",
    )
    spin_damping: float = param(
        0.006,
        unit="N m s/rad per N",
        ge=0.0,
        le=1.0,
        doc="Viscous spin resistance of the rubber per newton of normal force (0: pure "
        "Coulomb). Chosen so that a slip at the evaluations' opening lasts about as long "
        "as the paper's demonstrations (1.9 s per 180 deg); measured in docs/physics.",
    )
    slide_damping: float = param(
        10.0,
        unit="N s/m per N",
        ge=0.0,
        le=10000.0,
        doc="Viscous sliding resistance of the rubber per newton of normal force.",
    )

    def __post_init__(self) -> None:
        validate(self)

    def patch_radius_m(self, normal_force_n):
        """Contact patch radius (m) at a normal force (N); array-friendly."""
        n = np.maximum(normal_force_n, 0.0) / self.patch_ref_force_n
        return self.patch_radius_mm * 1e-3 * n**self.patch_exponent

    def spin_coefficient_m(self, friction: float, normal_force_n):
        """MuJoCo's spin friction coefficient (m): the pad's torque capacity per newton."""
        return _HERTZ_SPIN * friction * self.patch_radius_m(normal_force_n)


@dataclass(frozen=True)
class ArmConfig:
    """The end-effector: position and rotation about the grasp axis, rate-limited."""

    max_angular_speed_deg_s: float = param(
        180.0, unit="deg/s", gt=0.0, le=2000.0, doc="Rotation speed limit."
    )
    max_angular_accel_deg_s2: float = param(
        1500.0, unit="deg/s^2", gt=0.0, le=50000.0, doc="Rotation acceleration limit."
    )
    max_linear_speed_m_s: float = param(1.0, unit="m/s", gt=0.0, le=5.0, doc="Tool speed limit.")
    max_linear_accel_m_s2: float = param(
        8.0, unit="m/s^2", gt=0.0, le=100.0, doc="Tool acceleration limit."
    )
    home_position_m: tuple[float, ...] = param(
        (0.0, 0.0, 1.0), unit="m", ge=-3.0, le=3.0, doc="Tool position at reset (x, y, z)."
    )

    def __post_init__(self) -> None:
        validate(self)
        if len(self.home_position_m) != 3:
            raise ConfigError("arm.home_position_m must have 3 values (x, y, z)")


@dataclass(frozen=True)
class PhysicsConfig:
    """MuJoCo settings. The defaults are the measured ones that make a grasp hold."""

    timestep_s: float = param(
        0.002, unit="s", ge=0.0005, le=0.005, doc="Physics step; must divide 10 ms."
    )
    impratio: float = param(
        1000.0,
        ge=1.0,
        le=10000.0,
        doc="Friction-to-normal impedance ratio; high stops creep in a firm hold.",
    )
    cone: str = param(
        "elliptic",
        choices=("elliptic",),
        doc="Friction cone: elliptic only, the soft-finger limit surface of the pads (a "
        "pyramidal cone couples sliding and spin by a different law).",
    )
    iterations: int = param(50, ge=5, le=1000, doc="Solver iterations.")
    noslip_iterations: int = param(
        20,
        ge=0,
        le=1000,
        doc="MuJoCo's noslip solver: hard friction (no creep below the limit, results "
        "independent of the step); 0 leaves friction soft.",
    )

    def __post_init__(self) -> None:
        validate(self)
        n = CONTROL_DT_S / self.timestep_s
        if abs(n - round(n)) > 1e-9:
            raise ConfigError(
                f"physics.timestep_s = {self.timestep_s:g} must divide the {CONTROL_DT_S:g} s control period"
            )


@dataclass(frozen=True)
class RandomizationConfig:
    """Per-episode randomisation, drawn from the reset seed (0 = off)."""

    mass_rel: float = param(0.0, ge=0.0, le=0.5, doc="Object mass scaled by U(1 - x, 1 + x).")
    friction_rel: float = param(0.0, ge=0.0, le=0.5, doc="Friction scaled by U(1 - x, 1 + x).")
    grasp_offset_mm: float = param(0.0, unit="mm", ge=0.0, le=40.0, doc="Grasp offset + U(-x, x).")
    initial_angle_deg: float = param(
        0.0, unit="deg", ge=0.0, le=20.0, doc="Initial object angle + U(-x, x)."
    )


@dataclass(frozen=True)
class PivotWorldConfig:
    """Everything that defines a pivot world. Units are in the field names."""

    object: ObjectSpec = param(ObjectSpec(), doc="The grasped object.")
    gripper: GripperConfig = param(GripperConfig())
    pad: PadConfig = param(PadConfig())
    arm: ArmConfig = param(ArmConfig())
    physics: PhysicsConfig = param(PhysicsConfig())
    tactile: TaxelArrayConfig = param(TaxelArrayConfig())
    dynamic: DynamicSensorConfig = param(DynamicSensorConfig())
    randomization: RandomizationConfig = param(RandomizationConfig())
    accel_noise_m_s2: float = param(
        0.05, unit="m/s^2", ge=0.0, le=5.0, doc="Accelerometer noise (std)."
    )
    sensing_delay_steps: int = param(
        1,
        ge=0,
        le=20,
        doc="Control periods between a sensor reading and its arrival at the controller.",
    )
    hold_force_n: float = param(
        25.0,
        unit="N",
        gt=0.0,
        le=200.0,
        doc="Grip force of the firm hold formed at reset (25 N: twice the friction torque "
        "needed to hold the default bar horizontal).",
    )
    imu_position_mm: float = param(
        0.0,
        unit="mm",
        ge=-100.0,
        le=250.0,
        doc="Accelerometer position on the long axis, from the grasp point towards the centre "
        "of mass. At the pivot (0) the centripetal error of the label is smallest.",
    )
    drop_distance_mm: float = param(
        40.0,
        unit="mm",
        gt=1.0,
        le=200.0,
        doc="Grasped point slid further than this = dropped (the default bar reaches 50 mm "
        "beyond the grasp, the pad's half-width is 10 mm).",
    )
    injected_faults: tuple[FaultSpec, ...] = param(
        (),
        doc="Sensor and command faults (slipkit.core.faults): groups are the pads (0 left, "
        "1 right); applied to each observation as delivered and to each command as sent.",
    )

    def __post_init__(self) -> None:
        validate(self)
        if (self.tactile.rows, self.tactile.cols) != (TAXEL_ROWS, TAXEL_COLS):
            raise ConfigError(
                f"tactile.rows x tactile.cols = {self.tactile.rows} x {self.tactile.cols}: the "
                f"pivot world's pads are {TAXEL_ROWS} x {TAXEL_COLS} taxels (its observation, "
                "touch estimate and model inputs); allowed rows = 7, cols = 4"
            )
        for i, f in enumerate(self.injected_faults):
            if f.group >= N_PADS:
                raise ConfigError(
                    f"injected_faults[{i}].group = {f.group} is out of range: allowed -1 (both "
                    f"pads), 0 (left) or 1 (right)"
                )


def _pair_friction(config: PivotWorldConfig, obj: ObjectSpec, normal_force_n: float) -> list[float]:
    """The pad-object contact's five friction coefficients at a normal force: sliding (2),
    spin and rolling (2) (see :class:`PadConfig`)."""
    pad, mu = config.pad, obj.friction
    n = max(normal_force_n, _PATCH_MIN_FORCE_N)
    roll = float(pad.patch_radius_m(n))
    return [mu, mu, float(pad.spin_coefficient_m(mu, n)), roll, roll]


def build_mjcf(config: PivotWorldConfig, obj: ObjectSpec) -> str:
    """MJCF text for one pivot world with object ``obj`` (generated from parameters)."""
    g, tac, ph = config.gripper, config.tactile, config.physics
    pad_len, pad_h = (v * 1e-3 for v in tac.size_mm)
    half_stroke = g.stroke_mm * 1e-3 / 2
    kp, kd = g.servo_stiffness_n_m, g.servo_damping_n_s_m
    crown = config.pad.crown_radius_mm * 1e-3
    length, width, thick = obj.length_mm * 1e-3, obj.width_mm * 1e-3, obj.thickness_mm * 1e-3
    if obj.shape == "box":
        obj_geom = f'type="box" size="{fmt([length / 2, thick / 2, width / 2])}"'
    else:
        obj_geom = f'type="cylinder" size="{fmt([thick / 2, length / 2])}" quat="0.70710678 0 0.70710678 0"'
    nx, ny = tac.rows * tac.oversample, tac.cols * tac.oversample
    fingers, pairs = [], []
    friction = fmt(_pair_friction(config, obj, config.hold_force_n))
    solref = f"{obj.contact_timeconst_s:.6g} {obj.contact_dampratio:.6g}"
    for side, sign in (("left", 1.0), ("right", -1.0)):
        skin_quat = "0.70710678 -0.70710678 0 0" if sign > 0 else "0.70710678 0.70710678 0 0"
        face = -sign * _PAD_THICKNESS_M / 2  # the pad's inner face (local y)
        fingers.append(
            f"""
      <body name="finger_{side}" pos="0 {sign * (half_stroke + _PAD_THICKNESS_M / 2):.6g} 0">
        <joint name="finger_{side}" type="slide" axis="0 {-sign:g} 0" range="0 {half_stroke:.6g}"
               damping="2" armature="0.01"/>
        <geom name="pad_{side}" type="box" size="{fmt([pad_len / 2, _PAD_THICKNESS_M / 2, pad_h / 2])}"
              mass="{_FINGER_MASS_KG}" contype="0" conaffinity="0" rgba=".15 .15 .15 1"/>
        <geom name="crown_{side}" type="sphere" size="{crown:.6g}" pos="0 {face + sign * crown:.6g} 0"
              contype="2" conaffinity="0" mass="0" group="3" rgba=".15 .15 .15 0"/>
        <geom name="link_{side}" type="box" size="{fmt([0.03, 0.004, pad_h / 2])}"
              pos="{-(0.03 + pad_len / 2):.6g} {sign * 0.002:.6g} 0" contype="0" conaffinity="0"
              mass="0.02" rgba=".5 .5 .5 1"/>
        <geom name="skin_{side}" type="mesh" mesh="skin" pos="0 {face - sign * _SKIN_DEPTH_M:.6g} 0"
              quat="{skin_quat}" contype="0" conaffinity="0" mass="0" rgba="1 .6 .2 .4"/>
      </body>"""
        )
        pairs.append(
            f'    <pair name="pad_{side}" geom1="crown_{side}" geom2="object" condim="6" '
            f'friction="{friction}" solref="{solref}"/>'
        )
    home = config.arm.home_position_m
    return f"""
<mujoco model="slipkit_pivot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{ph.timestep_s:.6g}" cone="{ph.cone}" impratio="{ph.impratio:.6g}"
          iterations="{ph.iterations}" noslip_iterations="{ph.noslip_iterations}"
          integrator="implicitfast" solver="Newton"/>
  <asset>
    <mesh name="skin" builtin="plate" params="{nx} {ny}" scale="{fmt([pad_len / 2, pad_h / 2, 0.001])}"/>
  </asset>
  <worldbody>
    <light pos="0 -1 2" dir="0 1 -1"/>
    <body name="tool" pos="{fmt(home)}">
      <joint name="arm_x" type="slide" axis="1 0 0" armature="10000"/>
      <joint name="arm_y" type="slide" axis="0 1 0" armature="10000"/>
      <joint name="arm_z" type="slide" axis="0 0 1" armature="10000"/>
      <joint name="arm_a" type="hinge" axis="0 1 0" armature="10000"/>
      <geom name="palm" type="box" size="0.03 0.05 0.03" pos="-0.095 0 0" mass="0.5"
            contype="0" conaffinity="0" rgba=".3 .3 .35 1"/>
      <site name="tcp" size="0.002"/>{"".join(fingers)}
    </body>
    <body name="object" pos="0 0 0.5">
      <freejoint name="object"/>
      <geom name="object" {obj_geom} mass="{obj.mass_kg:.6g}" contype="0" conaffinity="0"
            rgba=".2 .5 .9 1"/>
      <site name="imu" size="0.002" pos="{(config.imu_position_mm - obj.grasp_offset_mm) * 1e-3:.6g} 0 0"/>
    </body>
  </worldbody>
  <contact>
{chr(10).join(pairs)}
  </contact>
  <tendon>
    <fixed name="grip">
      <joint joint="finger_left" coef="1"/>
      <joint joint="finger_right" coef="1"/>
    </fixed>
  </tendon>
  <equality>
    <joint joint1="finger_left" joint2="finger_right" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <general name="grip" tendon="grip" gainprm="{kp:.6g}" biastype="affine"
             biasprm="0 {-kp:.6g} {-kd:.6g}" ctrlrange="0 {2 * half_stroke:.6g}"
             forcerange="{-g.force_max_n:.6g} {g.force_max_n:.6g}"/>
  </actuator>
  <sensor>
    <tactile name="skin_left" geom="skin_left" mesh="skin"/>
    <tactile name="skin_right" geom="skin_right" mesh="skin"/>
  </sensor>
</mujoco>
"""


@dataclass(frozen=True)
class _PivotIds:
    """Ids and addresses of one compiled pivot world (read once per compilation)."""

    #: sensordata address and size of each pad's skin sensor
    adr: dict[str, tuple[int, int]]
    #: depth samples per skin
    n_samples: int
    qadr: dict[str, int]
    dadr: dict[str, int]
    qfinger: list[int]
    obj_body: int
    tool_body: int
    act: int
    skin_geoms: list[int]
    #: the pads' contact geoms (crowns) and their contact pairs with the object
    pad_geoms: list[int]
    pairs: list[int]
    tcp_site: int
    obj_geom: int
    imu_site: int
    sensor_flag: int
    n_sub: int
    #: arm angular speed and acceleration limits (rad/s, rad/s^2)
    w_max: float
    w_acc: float

    @classmethod
    def read(cls, m: mujoco.MjModel, config: PivotWorldConfig) -> _PivotIds:
        sensor = m.sensor
        adr = {
            name: (int(sensor(name).adr[0]), int(sensor(name).dim[0]))
            for name in ("skin_left", "skin_right")
        }
        joints = ("arm_x", "arm_y", "arm_z", "arm_a", "object")
        qadr = {n: int(m.joint(n).qposadr[0]) for n in joints}
        dadr = {n: int(m.joint(n).dofadr[0]) for n in joints}
        arm_q = [qadr[n] for n in joints[:4]]
        arm_v = [dadr[n] for n in joints[:4]]
        assert arm_q == [0, 1, 2, 3] and arm_v == [0, 1, 2, 3], "arm joints must come first"
        arm = config.arm
        return cls(
            adr=adr,
            n_samples=adr["skin_left"][1] // 3,
            qadr=qadr,
            dadr=dadr,
            qfinger=[int(m.joint(f"finger_{s}").qposadr[0]) for s in ("left", "right")],
            obj_body=m.body("object").id,
            tool_body=m.body("tool").id,
            act=m.actuator("grip").id,
            skin_geoms=[m.geom(f"skin_{s}").id for s in ("left", "right")],
            pad_geoms=[m.geom(f"crown_{s}").id for s in ("left", "right")],
            pairs=[m.pair(f"pad_{s}").id for s in ("left", "right")],
            tcp_site=m.site("tcp").id,
            obj_geom=m.geom("object").id,
            imu_site=m.site("imu").id,
            sensor_flag=int(mujoco.mjtDisableBit.mjDSBL_SENSOR),
            n_sub=int(round(CONTROL_DT_S / m.opt.timestep)),
            w_max=math.radians(arm.max_angular_speed_deg_s),
            w_acc=math.radians(arm.max_angular_accel_deg_s2),
        )


class _PivotViews:
    """Numpy views into one compiled model's and data's buffers, taken once per compilation.

    The per-physics-step code reads and writes through them: looking an array up on the
    MuJoCo model or data costs about as much as the arithmetic it feeds. MuJoCo keeps these
    buffers in place for the life of the data (``mj_resetData`` clears them in place).
    """

    __slots__ = (
        "opt",
        "gravity",
        "friction",
        "obj_qvel",
        "obj_xmat",
        "obj_xmat33",
        "obj_xpos",
        "obj_xipos",
        "obj_xfrc",
        "tcp_xpos",
        "tool_xmat",
        "tool_xpos",
        "imu_xmat",
        "arm_qpos",
        "arm_qvel",
        "ctrl",
        "skins",
    )

    def __init__(self, m: mujoco.MjModel, d: mujoco.MjData, ids: _PivotIds) -> None:
        body, q = ids.obj_body, ids.dadr["object"]
        self.opt = m.opt
        self.gravity = m.opt.gravity
        self.friction = [m.pair_friction[pair] for pair in ids.pairs]
        self.obj_qvel = d.qvel[q : q + 6]
        self.obj_xmat = d.xmat[body]
        self.obj_xmat33 = self.obj_xmat.reshape(3, 3)
        self.obj_xpos = d.xpos[body]
        self.obj_xipos = d.xipos[body]
        self.obj_xfrc = d.xfrc_applied[body]
        self.tcp_xpos = d.site_xpos[ids.tcp_site]
        self.tool_xmat = d.xmat[ids.tool_body].reshape(3, 3)
        self.tool_xpos = d.xpos[ids.tool_body]
        self.imu_xmat = d.site_xmat[ids.imu_site].reshape(3, 3)
        self.arm_qpos = d.qpos[0:4]
        self.arm_qvel = d.qvel[0:4]
        self.ctrl = d.ctrl
        # both skins' sensor data, (pad, depth / velocity x / velocity y, sample)
        start, size = ids.adr["skin_left"]
        assert ids.adr["skin_right"][0] == start + size, "the skins' sensor data must be adjacent"
        self.skins = d.sensordata[start : start + 2 * size].reshape(2, 3, ids.n_samples)


def _zeros(n: int):
    return dataclasses.field(default_factory=lambda: np.zeros(n))


@dataclass
class _PivotEpisode:
    """What one episode changes as it runs (set by :meth:`PivotWorld.reset`)."""

    rng: np.random.Generator
    taxels: list[TaxelArray]
    #: the same arrays, read in one vectorised pass
    taxel_set: TaxelArrays
    dynamic: list[DynamicSensor]
    #: each pad's last non-empty depth samples (the footprint the elastomer still shows),
    #: (pad, sample)
    last_depth: np.ndarray
    #: arm angle ``a`` (rad) and its target
    arm_angle: float
    arm_target_angle: float
    #: gripper servo reference (finger gap, m) and the register settings
    grip_ref_m: float
    grip_settings: dict[str, int]
    #: the grasp point in the object frame (m)
    grasp_local: np.ndarray
    #: last true and accelerometer angles (deg, unwrapped)
    angle_prev: float
    accel_prev: float
    #: delayed observations (the sensing delay)
    obs_buffer: collections.deque
    #: arm slide offsets from the home position (m), velocities, targets; angular rate
    arm_pos: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    arm_vel: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    arm_target_pos: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    arm_rate: float = 0.0
    #: the arm's velocity at the last observation (m/s): its change is the reported acceleration
    arm_vel_observed: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: commands waiting out the gripper's latency: (due time s, command)
    pending: collections.deque = dataclasses.field(default_factory=collections.deque)
    #: episode start, MuJoCo time (s)
    time0: float = 0.0
    #: pad normal forces of this frame and the last (N)
    frame_force: np.ndarray = _zeros(2)
    #: a constant external force and torque on the object (world frame, at its COM)
    external_load: np.ndarray = _zeros(6)
    #: the pad law's constants for this object: patch scale (m / N^x), exponent x, spin
    #: coefficient per metre of patch, slide and spin damping (see :class:`PadConfig`)
    pad_law: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    #: the pads' normal forces after the last physics step (N)
    last_force: tuple[float, float] = (0.0, 0.0)
    force_prev: np.ndarray = _zeros(2)
    imu_vel_prev: np.ndarray = _zeros(3)
    accel_reading: np.ndarray = _zeros(3)
    #: grasped point in the pad plane at the start, and its slip (mm)
    slip_ref: np.ndarray = _zeros(2)
    slip_prev: np.ndarray = _zeros(2)
    slip_speed: float = 0.0
    ang_vel: float = 0.0


class _NoiseLayout:
    """How one frame's block of standard normal draws is laid out: per pad, its taxels
    then its dynamic channel; then the IMU's three axes (0 where a sensor has no noise)."""

    __slots__ = ("taxels", "dynamic", "accel", "per_pad", "size")

    def __init__(self, config: PivotWorldConfig) -> None:
        t = config.tactile
        self.taxels = t.rows * t.cols if t.noise_kpa > 0.0 else 0
        self.dynamic = 1 if config.dynamic.noise > 0.0 else 0
        self.accel = 3 if config.accel_noise_m_s2 > 0.0 else 0
        self.per_pad = self.taxels + self.dynamic
        self.size = N_PADS * self.per_pad + self.accel


def _rate_limited(x: float, v: float, target: float, vmax: float, amax: float, dt: float):
    """One step of a time-optimal (trapezoidal) tracker towards ``target``."""
    err = target - x
    if abs(err) < 1e-12 and abs(v) < amax * dt:
        return target, 0.0
    v_des = math.copysign(min(vmax, math.sqrt(2.0 * amax * abs(err))), err)
    dv = max(-amax * dt, min(amax * dt, v_des - v))
    v_new = v + dv
    x_new = x + v_new * dt
    if (target - x_new) * err < 0.0 and abs(v_new) <= amax * dt * 2:
        return target, 0.0
    return x_new, v_new


class PivotWorld(MujocoWorld[PivotObservation, PivotCommand, PivotGroundTruth]):
    """The simulated pivot world. See the module docstring for frames and angles.

    Example:
        >>> world = PivotWorld()
        >>> obs = world.reset(seed=0, ee_angle_deg=10.0)
        >>> obs = world.step(PivotCommand(grip_position=world.closing_for_force(3.0)))
    """

    control_dt_s = CONTROL_DT_S

    def __init__(self, config: PivotWorldConfig | None = None, **overrides: Any) -> None:
        config = config or PivotWorldConfig()
        if overrides:
            config = dataclasses.replace(config, **overrides)
        super().__init__(config.drop_distance_mm)
        self.config = config
        self.object: ObjectSpec = config.object
        self._ids: _PivotIds | None = None
        self._views: _PivotViews | None = None
        self._ep: _PivotEpisode | None = None
        self._noise_layout = _NoiseLayout(config)
        self._faults = self._fault_layer(None)

    def _fault_layer(self, seed: int | None) -> FaultLayer:
        t = self.config.tactile
        shape = (N_PADS, t.rows, t.cols)
        return FaultLayer(self.config.injected_faults, "taxels_kpa", shape, t.full_scale_kpa, seed)

    # ------------------------------------------------------------------ building
    def _build_xml(self, key: ObjectSpec) -> str:
        return build_mjcf(self.config, key)

    def _on_compiled(self) -> None:
        self._ids = _PivotIds.read(self._model, self.config)
        self._views = _PivotViews(self._model, self._data, self._ids)
        self._set_pin_joint("object")

    def _skin_sample_positions_mm(self, side: int) -> tuple[np.ndarray, np.ndarray]:
        """Sample points of one pad's skin in tool coordinates: (along x, across z) in mm."""
        ids = self._ids
        m, d = self._model, self._data
        gid = ids.skin_geoms[side]
        mesh = int(m.geom_dataid[gid])
        start, count = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
        verts = m.mesh_vert[start : start + count]
        world = d.geom_xpos[gid] + verts @ d.geom_xmat[gid].reshape(3, 3).T
        tool_r = d.xmat[ids.tool_body].reshape(3, 3)
        local = (world - d.xpos[ids.tool_body]) @ tool_r
        return local[:, 0] * 1e3, local[:, 2] * 1e3

    # ------------------------------------------------------------------ helpers
    def closing_for_force(self, force_n: float, obj: ObjectSpec | None = None) -> int:
        """The closing value g whose servo target gives about ``force_n`` of grip force
        on ``obj`` (default: the current object): contact position + force / servo
        stiffness. It knows the object's size: for recording protocols and tests, never
        for a controller (which opens by touch, see ``experiments.episode.touch_opening``)."""
        g = self.config.gripper
        contact_mm = g.stroke_mm - (obj or self.object).thickness_mm
        target_mm = contact_mm + force_n / g.servo_stiffness_n_m * 1e3
        return int(np.clip(round(target_mm / g.mm_per_count), CLOSING_OPEN, CLOSING_MAX))

    def _speed_m_s(self, setting: int) -> float:
        g = self.config.gripper
        return (
            g.speed_min_mm_s + (g.speed_max_mm_s - g.speed_min_mm_s) * setting / CLOSING_MAX
        ) * 1e-3

    def _force_n(self, setting: int) -> float:
        g = self.config.gripper
        return g.force_min_n + (g.force_max_n - g.force_min_n) * setting / CLOSING_MAX

    # ------------------------------------------------------------------ episode
    def reset(
        self,
        seed: int | None = None,
        ee_angle_deg: float = 0.0,
        object_angle_deg: float = 0.0,
        grip_position: int | None = None,
        **conditions: Any,
    ) -> PivotObservation:
        """Form a firm grasp and return the first observation.

        Args:
            seed: seeds randomisation and every sensor's noise for this episode.
            ee_angle_deg: end-effector angle ``a`` at the start.
            object_angle_deg: object angle relative to the end-effector (theta - a).
            grip_position: closing value of the hold; default: ``hold_force_n``.
            conditions: ``object=ObjectSpec(...)`` replaces the configured object.
        """
        unknown = sorted(set(conditions) - {"object"})
        if unknown:
            raise ConfigError(f"reset() got unknown condition {unknown[0]!r}; allowed: object")
        rng = np.random.default_rng(seed)
        obj, jitter_deg = self._randomised(conditions.get("object", self.config.object), rng)
        rel_angle = object_angle_deg + jitter_deg
        self.object = obj
        self._ensure_model(obj)
        self._ep = self._new_episode(rng, ee_angle_deg, ee_angle_deg + rel_angle, grip_position)
        self._form_grasp(math.radians(ee_angle_deg + rel_angle))
        obs = self._observe()
        for _ in range(self.config.sensing_delay_steps + 1):
            self._ep.obs_buffer.append(obs)
        self._faults = self._fault_layer(seed)
        return self._faults.observe(obs)

    def _randomised(self, base: ObjectSpec, rng: np.random.Generator) -> tuple[ObjectSpec, float]:
        """This episode's object (mass, friction, grasp point drawn around ``base``) and the
        random part of its start angle relative to the end-effector (deg)."""
        rz = self.config.randomization
        obj = base
        if rz.mass_rel or rz.friction_rel or rz.grasp_offset_mm:
            obj = base.with_(
                mass_kg=base.mass_kg * rng.uniform(1 - rz.mass_rel, 1 + rz.mass_rel),
                friction=base.friction * rng.uniform(1 - rz.friction_rel, 1 + rz.friction_rel),
                grasp_offset_mm=float(
                    np.clip(
                        base.grasp_offset_mm + rng.uniform(-rz.grasp_offset_mm, rz.grasp_offset_mm),
                        0.0,
                        base.length_mm / 2 - 10.0,
                    )
                ),
            )
        jitter_deg = (
            rng.uniform(-rz.initial_angle_deg, rz.initial_angle_deg)
            if rz.initial_angle_deg
            else 0.0
        )
        return obj, jitter_deg

    def _new_episode(
        self,
        rng: np.random.Generator,
        ee_angle_deg: float,
        theta_deg: float,
        grip_position: int | None,
    ) -> _PivotEpisode:
        """Sensors of this episode (fixed gains and dead taxels drawn from the seed), the arm
        at rest at ``ee_angle_deg``, the fingers just short of contact with the servo
        reference at contact; ``theta_deg`` is the object's start angle."""
        m, d, cfg, obj = self._model, self._data, self.config, self.object
        mujoco.mj_forward(m, d)
        taxels = []
        for side in (0, 1):
            along, across = self._skin_sample_positions_mm(side)
            taxels.append(TaxelArray(cfg.tactile, along, across, rng))
        n = self._ids.n_samples
        g = cfg.gripper
        contact_gap_m = (g.stroke_mm - obj.thickness_mm) * 1e-3 / 2
        for q in self._ids.qfinger:
            d.qpos[q] = max(contact_gap_m - 0.0003, 0.0)
        hold = self.closing_for_force(cfg.hold_force_n) if grip_position is None else grip_position
        angle = math.radians(ee_angle_deg)
        # (the tool body sits at the home position; the slide joints are offsets from it)
        return _PivotEpisode(
            rng=rng,
            taxels=taxels,
            taxel_set=TaxelArrays(taxels),
            dynamic=[DynamicSensor(cfg.dynamic), DynamicSensor(cfg.dynamic)],
            last_depth=np.zeros((2, n)),
            arm_angle=angle,
            arm_target_angle=angle,
            grip_ref_m=2 * contact_gap_m,
            grip_settings={"position": int(hold), "speed": CLOSING_MAX, "force": CLOSING_MAX},
            grasp_local=np.array([-obj.grasp_offset_mm * 1e-3, 0.0, 0.0]),
            angle_prev=theta_deg,
            accel_prev=theta_deg,
            obs_buffer=collections.deque(maxlen=cfg.sensing_delay_steps + 1),
            pad_law=(
                cfg.pad.patch_radius_mm * 1e-3 / cfg.pad.patch_ref_force_n**cfg.pad.patch_exponent,
                cfg.pad.patch_exponent,
                _HERTZ_SPIN * obj.friction,
                cfg.pad.slide_damping,
                cfg.pad.spin_damping,
            ),
        )

    def _form_grasp(self, theta: float) -> None:
        """Place the object (grasp point at the TCP, at angle ``theta``), form the grasp with
        the object held in place, then let go and settle; time and slip start from here."""
        m, d, ep = self._model, self._data, self._ep
        self._apply_force_limit()
        self._set_arm_state()
        self._place_object(theta)
        mujoco.mj_forward(m, d)
        self._capture_pin()
        self.drop.reset()
        for _ in range(20):
            self._advance(pinned=True)
        for _ in range(10):
            self._advance(pinned=False)
        ep.time0 = d.time
        ep.force_prev = ep.frame_force.copy()
        ep.slip_ref = self._grasp_in_tool()

    def _place_object(self, theta: float) -> None:
        ids = self._ids
        d = self._data
        tool_pos = d.xpos[ids.tool_body].copy()
        axis = np.array([math.sin(theta), 0.0, math.cos(theta)])
        com = tool_pos - axis * self._ep.grasp_local[0]  # grasp point at the TCP
        half = (theta - math.pi / 2) / 2  # local x -> axis: rotation about y by theta - 90 deg
        quat = np.array([math.cos(half), 0.0, math.sin(half), 0.0])
        q = ids.qadr["object"]
        d.qpos[q : q + 3] = com
        d.qpos[q + 3 : q + 7] = quat
        d.qvel[ids.dadr["object"] : ids.dadr["object"] + 6] = 0.0

    def _set_arm_state(self) -> None:
        """Prescribe the arm joints (x, y, z, a): the arm follows its trajectory exactly."""
        ep, v = self._ep, self._views
        pos, vel = ep.arm_pos, ep.arm_vel
        v.arm_qpos[:] = (pos[0], pos[1], pos[2], ep.arm_angle)
        v.arm_qvel[:] = (vel[0], vel[1], vel[2], ep.arm_rate)

    def _apply_force_limit(self) -> None:
        f = self._force_n(self._ep.grip_settings["force"])
        self._model.actuator_forcerange[self._ids.act] = (-f, f)

    def _apply_command(self, cmd: PivotCommand) -> None:
        ep = self._ep
        changed_force = False
        if cmd.grip_position is not None:
            ep.grip_settings["position"] = int(cmd.grip_position)
        if cmd.grip_speed is not None:
            ep.grip_settings["speed"] = int(cmd.grip_speed)
        if cmd.grip_force is not None:
            ep.grip_settings["force"] = int(cmd.grip_force)
            changed_force = True
        if cmd.ee_angle_deg is not None:
            ep.arm_target_angle = math.radians(cmd.ee_angle_deg)
        if cmd.ee_position_m is not None:
            home = self.config.arm.home_position_m
            ep.arm_target_pos = [float(p - h) for p, h in zip(cmd.ee_position_m, home, strict=True)]
        if changed_force:
            self._apply_force_limit()

    # ------------------------------------------------------------------ stepping
    def step(self, command: PivotCommand | None = None) -> PivotObservation:
        ep = self._ep
        if command is not None:
            if not isinstance(command, PivotCommand):
                raise TypeError(f"command must be a PivotCommand, got {type(command).__name__}")
            command, extra_s = self._faults.command(self._data.time - ep.time0, command)
            if command is not None:
                due = self._data.time + self.config.gripper.command_latency_s + extra_s
                ep.pending.append((due, command))
        self._advance(pinned=False)
        ep.obs_buffer.append(self._observe())
        return self._faults.observe(ep.obs_buffer[0])

    def _advance(self, pinned: bool) -> None:
        """One control period: the physics sub-steps, with the arm and servo references.

        Sensors (the costly tactile rendering) are computed on the last sub-step only;
        the pads' normal forces are averaged over every sub-step, which removes the blank
        frames that finger bounce during fast sliding would otherwise cause. This runs on
        every physics step: plain floats and the cached buffer views (:class:`_PivotViews`).
        """
        ep, ids, v = self._ep, self._ids, self._views
        m, d = self._model, self._data
        opt, sensor_flag, act, ctrl = v.opt, ids.sensor_flag, ids.act, v.ctrl
        n_sub = ids.n_sub
        force_l = force_r = 0.0
        f_l, f_r = ep.last_force
        step, target = self._grip_motion()
        moving = self._arm_moving()
        pending = ep.pending
        set_arm, laws, normal_forces = (
            self._set_arm_state,
            self._pad_contact_laws,
            self._pad_normal_forces,
        )
        mj_step, last = mujoco.mj_step, n_sub - 1
        for k in range(n_sub):
            if pending and pending[0][0] <= d.time + 1e-12:
                while pending and pending[0][0] <= d.time + 1e-12:
                    self._apply_command(pending.popleft()[1])
                step, target = self._grip_motion()
                moving = self._arm_moving()
            ref = ep.grip_ref_m
            ref += max(-step, min(step, target - ref))
            ctrl[act] = ep.grip_ref_m = ref
            if moving:
                self._move_arm()
                moving = self._arm_moving()
            set_arm()
            if pinned:
                self._pin()
            laws(f_l, f_r)
            if k == last:
                opt.disableflags &= ~sensor_flag
            else:
                opt.disableflags |= sensor_flag
            mj_step(m, d)
            f_l, f_r = normal_forces()
            force_l += f_l
            force_r += f_r
        if pinned:
            self._pin()
        ep.last_force = (f_l, f_r)
        ep.frame_force = np.array([force_l, force_r]) / n_sub

    def _grip_motion(self) -> tuple[float, float]:
        """The servo reference's largest change per physics step (m) and its target (m)."""
        ep, g = self._ep, self.config.gripper
        step = self._speed_m_s(ep.grip_settings["speed"]) * self._model.opt.timestep
        return step, ep.grip_settings["position"] * g.mm_per_count * 1e-3

    def _move_arm(self) -> None:
        """One physics step of the arm's rate-limited trajectory towards its targets."""
        ep, ids, arm = self._ep, self._ids, self.config.arm
        dt = self._model.opt.timestep
        ep.arm_angle, ep.arm_rate = _rate_limited(
            ep.arm_angle, ep.arm_rate, ep.arm_target_angle, ids.w_max, ids.w_acc, dt
        )
        for i in range(3):
            ep.arm_pos[i], ep.arm_vel[i] = _rate_limited(
                ep.arm_pos[i],
                ep.arm_vel[i],
                ep.arm_target_pos[i],
                arm.max_linear_speed_m_s,
                arm.max_linear_accel_m_s2,
                dt,
            )

    def _pad_contact_laws(self, f_l: float, f_r: float) -> None:
        """Set the pads' contact friction and the rubber's viscous resistance for the next
        physics step from the pads' last normal forces (see :class:`PadConfig`). Plain
        floats: this runs on every physics step."""
        v, ep = self._views, self._ep
        scale, exponent, spin_per_m, slide_damping, spin_damping = ep.pad_law
        radius = scale * max(f_l, _PATCH_MIN_FORCE_N) ** exponent
        v.friction[0][2:5] = (spin_per_m * radius, radius, radius)
        radius = scale * max(f_r, _PATCH_MIN_FORCE_N) ** exponent
        v.friction[1][2:5] = (spin_per_m * radius, radius, radius)
        load = ep.external_load
        total = f_l + f_r
        if total <= 0.0 or not (spin_damping or slide_damping):
            v.obj_xfrc[:] = load
            return
        # linear velocity (world frame) and angular velocity (body frame) of the object
        v0, _, v2, wl0, wl1, wl2 = v.obj_qvel.tolist()
        r = v.obj_xmat.tolist()
        w0 = r[0] * wl0 + r[1] * wl1 + r[2] * wl2
        w1 = r[3] * wl0 + r[4] * wl1 + r[5] * wl2
        w2 = r[6] * wl0 + r[7] * wl1 + r[8] * wl2
        tx, ty, tz = v.tcp_xpos.tolist()
        bx, by, bz = v.obj_xpos.tolist()
        px, py, pz = tx - bx, ty - by, tz - bz
        arm_vel = ep.arm_vel
        # the object's velocity at the grasp point relative to the pads, in the pad plane
        # (the grasp axis is world y): v + w x p - v_arm
        vx = v0 + w1 * pz - w2 * py - arm_vel[0]
        vz = v2 + w0 * py - w1 * px - arm_vel[2]
        c = slide_damping * total
        fx, fz = -c * vx, -c * vz
        cx, cy, cz = v.obj_xipos.tolist()
        lx, ly, lz = tx - cx, ty - cy, tz - cz  # lever from the centre of mass
        spin = -spin_damping * total * (w1 - ep.arm_rate)
        l0, l1, l2, l3, l4, l5 = load.tolist()
        v.obj_xfrc[:] = (
            l0 + fx,
            l1,
            l2 + fz,
            l3 + ly * fz,
            l4 + lz * fx - lx * fz + spin,
            l5 - ly * fx,
        )

    @property
    def ee_angle_deg(self) -> float:
        """The end-effector's angle now (the observation's is delayed by sensing)."""
        return math.degrees(self._ep.arm_angle)

    def set_external_load(self, force_n=(0.0, 0.0, 0.0), torque_nm=(0.0, 0.0, 0.0)) -> None:
        """A constant force and torque (world frame, at the object's centre of mass) from
        now on: disturbances and the physics validation's test loads."""
        self._ep.external_load = np.concatenate([force_n, torque_nm]).astype(float)

    def _arm_moving(self) -> bool:
        ep = self._ep
        return (
            ep.arm_rate != 0.0
            or ep.arm_angle != ep.arm_target_angle
            or ep.arm_vel != [0.0, 0.0, 0.0]
            or ep.arm_pos != ep.arm_target_pos
        )

    def _pad_normal_forces(self) -> tuple[float, float]:
        """Normal force (N) between each pad and the object, from the solver's forces."""
        d = self._data
        if not d.ncon:
            return 0.0, 0.0
        contact = d.contact
        efc = d.efc_force.tolist()  # the first row of an elliptic contact is its normal force
        ids = self._ids
        pad_l, pad_r, obj = ids.pad_geoms[0], ids.pad_geoms[1], ids.obj_geom
        left = right = 0.0
        for (g1, g2), a in zip(contact.geom.tolist(), contact.efc_address.tolist(), strict=True):
            other = g2 if g1 == obj else g1 if g2 == obj else -1
            if other == pad_l:
                left += efc[a]
            elif other == pad_r:
                right += efc[a]
        return left, right

    # ------------------------------------------------------------------ reading
    def _grasp_in_tool(self) -> np.ndarray:
        v = self._views
        p = v.obj_xpos + v.obj_xmat33 @ self._ep.grasp_local
        local = (p - v.tool_xpos) @ v.tool_xmat
        return local[::2] * 1e3

    def _observe(self) -> PivotObservation:
        ep, ids, v = self._ep, self._ids, self._views
        d, cfg = self._data, self.config
        force = ep.frame_force
        force_rate = ((force - ep.force_prev) / CONTROL_DT_S).tolist()
        ep.force_prev = force.copy()
        forces = force.tolist()
        taxel_noise, dynamic_noise, accel_noise = self._noise_draws()
        depth = v.skins[:, 0].copy()  # (pad, sample)
        for side, hit in enumerate(depth.any(axis=1).tolist()):
            if hit:
                ep.last_depth[side] = depth[side]
            elif forces[side] > 0.0:
                # The pad bounced off at the instant of the sample but carried load during
                # the frame: the elastomer still shows the last footprint.
                depth[side] = ep.last_depth[side]
        taxel_set = ep.taxel_set
        ideal = taxel_set.ideal_images(depth, forces)
        taxels = taxel_set.read(ideal, taxel_noise)
        speed = np.hypot(v.skins[:, 1], v.skins[:, 2])
        dyn = np.empty(2)
        for side, load in enumerate(depth.sum(axis=1).tolist()):
            if load > 0.0 and forces[side] > 0.05:
                slip = float(depth[side] @ speed[side] / load) * 1e3
            else:
                slip = 0.0
            dyn[side] = ep.dynamic[side].update_with_draw(
                slip, force_rate[side], CONTROL_DT_S, dynamic_noise[side]
            )
        accel = self._accelerometer()
        if cfg.accel_noise_m_s2 > 0.0:
            accel += cfg.accel_noise_m_s2 * accel_noise
        ep.accel_reading = accel
        closing = (d.qpos[ids.qfinger[0]] + d.qpos[ids.qfinger[1]]) * 1e3 / cfg.gripper.mm_per_count
        self._update_truth(forces)
        vel = np.array(ep.arm_vel)
        tool_accel = (vel - ep.arm_vel_observed) / CONTROL_DT_S
        ep.arm_vel_observed = list(ep.arm_vel)
        return PivotObservation(
            time_s=round(d.time - ep.time0, 9),
            taxels_kpa=taxels,
            dynamic=dyn,
            ee_angle_deg=math.degrees(ep.arm_angle),
            grip_closing=float(closing),
            accelerometer_m_s2=accel,
            tool_position_m=np.array(ep.arm_pos),
            tool_velocity_m_s=vel,
            tool_accel_m_s2=tool_accel,
        )

    def _noise_draws(self) -> tuple[np.ndarray | None, list[float], np.ndarray | None]:
        """One frame's standard normal draws, in one block in the order the sensors drew
        them one at a time: the left pad's taxels, its dynamic channel, the right pad's,
        the IMU. Returns (all taxels pad by pad, each pad's dynamic channel, the IMU's),
        None or 0.0 where a sensor has no noise."""
        layout = self._noise_layout
        if not layout.size:
            return None, [0.0, 0.0], None
        z = self._ep.rng.standard_normal(layout.size)
        n = layout.per_pad
        per_pad = z[: N_PADS * n].reshape(N_PADS, n)
        taxels = per_pad[:, : layout.taxels].ravel() if layout.taxels else None
        dynamic = per_pad[:, layout.taxels].tolist() if layout.dynamic else [0.0, 0.0]
        return taxels, dynamic, z[N_PADS * n :] if layout.accel else None

    def _site_velocity(self) -> np.ndarray:
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self._model, self._data, mujoco.mjtObj.mjOBJ_SITE, self._ids.imu_site, vel, 0
        )
        return vel[3:]

    def _accelerometer(self) -> np.ndarray:
        """Specific force at the IMU in the object frame, averaged over the control period.

        An accelerometer sampled at 100 Hz integrates over its sample interval (its output
        data rate filter); the velocity change over the period is exactly that average, and
        it keeps contact impulses of single physics steps out of the labels.
        """
        v = self._views
        vel = self._site_velocity()
        accel_world = (vel - self._ep.imu_vel_prev) / CONTROL_DT_S - v.gravity
        self._ep.imu_vel_prev = vel
        return accel_world @ v.imu_xmat

    def _update_truth(self, force: list[float]) -> None:
        ep, v = self._ep, self._views
        r = v.obj_xmat  # the object's x axis is its first column
        ep.angle_prev = unwrap_deg(math.degrees(math.atan2(r[0], r[6])), ep.angle_prev)
        ep.accel_prev = unwrap_deg(accel_angle_deg(ep.accel_reading), ep.accel_prev)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self._model, self._data, mujoco.mjtObj.mjOBJ_BODY, self._ids.obj_body, vel, 0
        )
        ep.ang_vel = math.degrees(vel[1])
        grasp = self._grasp_in_tool()  # the grasped point in the pad plane (mm)
        slip = grasp - ep.slip_ref
        step = slip - ep.slip_prev
        ep.slip_speed = math.sqrt(step.dot(step)) / CONTROL_DT_S  # as np.linalg.norm
        ep.slip_prev = slip
        touching = not (force[0] < 0.01 and force[1] < 0.01)
        self.drop.update(touching, math.sqrt(slip.dot(slip)), CONTROL_DT_S)

    def ground_truth(self) -> PivotGroundTruth:
        ep = self._ep
        d = self._data
        return PivotGroundTruth(
            time_s=round(d.time - ep.time0, 9),
            angle_deg=ep.angle_prev,
            angular_velocity_deg_s=ep.ang_vel,
            accel_angle_deg=ep.accel_prev,
            slip_mm=ep.slip_prev.copy(),
            slip_speed_mm_s=ep.slip_speed,
            normal_force_n=ep.frame_force.copy(),
            dropped=self.drop.dropped,
        )
