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
from slipkit.core.mjcf import compile_once, fmt
from slipkit.core.world import World
from slipkit.pivot.interface import (
    CONTROL_DT_S,
    FEATURE_NAMES,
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
)

__all__ = [
    "GripperConfig",
    "ArmConfig",
    "PhysicsConfig",
    "RandomizationConfig",
    "PivotWorldConfig",
    "PivotCommand",
    "PivotObservation",
    "PivotGroundTruth",
    "PivotWorld",
    "FEATURE_NAMES",
    "build_mjcf",
]

_PAD_THICKNESS_M = 0.004
_FINGER_MASS_KG = 0.05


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
        return self.stroke_mm / 255.0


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
    cone: str = param("elliptic", choices=("elliptic", "pyramidal"), doc="Friction cone.")
    iterations: int = param(50, ge=5, le=1000, doc="Solver iterations.")

    def __post_init__(self) -> None:
        validate(self)
        n = CONTROL_DT_S / self.timestep_s
        if abs(n - round(n)) > 1e-9:
            raise ConfigError(
                f"physics.timestep_s = {self.timestep_s:g} must divide the 0.01 s control period"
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

    def __post_init__(self) -> None:
        validate(self)


def build_mjcf(config: PivotWorldConfig, obj: ObjectSpec) -> str:
    """MJCF text for one pivot world with object ``obj`` (generated from parameters)."""
    g, tac, ph = config.gripper, config.tactile, config.physics
    pad_len, pad_h = (v * 1e-3 for v in tac.size_mm)
    half_stroke = g.stroke_mm * 1e-3 / 2
    kp, kd = g.servo_stiffness_n_m, g.servo_damping_n_s_m
    contact = (
        f'condim="4" friction="{obj.friction:.6g} {obj.torsional_friction_mm * 1e-3:.6g} 0.0001" '
        f'solref="{obj.contact_timeconst_s:.6g} {obj.contact_dampratio:.6g}"'
    )
    length, width, thick = obj.length_mm * 1e-3, obj.width_mm * 1e-3, obj.thickness_mm * 1e-3
    if obj.shape == "box":
        obj_geom = f'type="box" size="{fmt([length / 2, thick / 2, width / 2])}"'
    else:
        obj_geom = f'type="cylinder" size="{fmt([thick / 2, length / 2])}" quat="0.70710678 0 0.70710678 0"'
    nx, ny = tac.rows * tac.oversample, tac.cols * tac.oversample
    fingers = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        skin_quat = "0.70710678 -0.70710678 0 0" if sign > 0 else "0.70710678 0.70710678 0 0"
        fingers.append(
            f"""
      <body name="finger_{side}" pos="0 {sign * (half_stroke + _PAD_THICKNESS_M / 2):.6g} 0">
        <joint name="finger_{side}" type="slide" axis="0 {-sign:g} 0" range="0 {half_stroke:.6g}"
               damping="2" armature="0.01"/>
        <geom name="pad_{side}" type="box" size="{fmt([pad_len / 2, _PAD_THICKNESS_M / 2, pad_h / 2])}"
              mass="{_FINGER_MASS_KG}" contype="1" conaffinity="1" {contact} rgba=".15 .15 .15 1"/>
        <geom name="link_{side}" type="box" size="{fmt([0.03, 0.004, pad_h / 2])}"
              pos="{-(0.03 + pad_len / 2):.6g} {sign * 0.002:.6g} 0" contype="0" conaffinity="0"
              mass="0.02" rgba=".5 .5 .5 1"/>
        <geom name="skin_{side}" type="mesh" mesh="skin" pos="0 {-sign * _PAD_THICKNESS_M / 2:.6g} 0"
              quat="{skin_quat}" contype="0" conaffinity="0" mass="0" rgba="1 .6 .2 .4"/>
      </body>"""
        )
    home = config.arm.home_position_m
    return f"""
<mujoco model="slipkit_pivot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{ph.timestep_s:.6g}" cone="{ph.cone}" impratio="{ph.impratio:.6g}"
          iterations="{ph.iterations}" integrator="implicitfast" solver="Newton"/>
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
      <geom name="object" {obj_geom} mass="{obj.mass_kg:.6g}" contype="1" conaffinity="1"
            {contact} rgba=".2 .5 .9 1"/>
      <site name="imu" size="0.002" pos="{(config.imu_position_mm - obj.grasp_offset_mm) * 1e-3:.6g} 0 0"/>
    </body>
  </worldbody>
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


class PivotWorld(World[PivotObservation, PivotCommand, PivotGroundTruth]):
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
        self.config = config
        self._model: mujoco.MjModel | None = None
        self._model_key: ObjectSpec | None = None
        self.object: ObjectSpec = config.object

    # ------------------------------------------------------------------ building
    def _compile(self, obj: ObjectSpec) -> None:
        if not compile_once(self, obj, lambda: build_mjcf(self.config, obj)):
            return
        m = self._model
        sensor = m.sensor
        self._adr = {
            name: (int(sensor(name).adr[0]), int(sensor(name).dim[0]))
            for name in ("skin_left", "skin_right")
        }
        self._n_samples = self._adr["skin_left"][1] // 3
        self._qadr = {
            n: int(m.joint(n).qposadr[0]) for n in ("arm_x", "arm_y", "arm_z", "arm_a", "object")
        }
        self._dadr = {
            n: int(m.joint(n).dofadr[0]) for n in ("arm_x", "arm_y", "arm_z", "arm_a", "object")
        }
        self._qfinger = [int(m.joint(f"finger_{s}").qposadr[0]) for s in ("left", "right")]
        arm_q = [self._qadr[n] for n in ("arm_x", "arm_y", "arm_z", "arm_a")]
        arm_v = [self._dadr[n] for n in ("arm_x", "arm_y", "arm_z", "arm_a")]
        assert arm_q == [0, 1, 2, 3] and arm_v == [0, 1, 2, 3], "arm joints must come first"
        self._obj_body = m.body("object").id
        self._tool_body = m.body("tool").id
        self._act = m.actuator("grip").id
        self._skin_geoms = [m.geom(f"skin_{s}").id for s in ("left", "right")]
        self._pad_geoms = [m.geom(f"pad_{s}").id for s in ("left", "right")]
        self._obj_geom = m.geom("object").id
        self._imu_site = m.site("imu").id
        self._elliptic = self.config.physics.cone == "elliptic"
        self._sensor_flag = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self._n_sub = int(round(CONTROL_DT_S / m.opt.timestep))
        arm = self.config.arm
        self._w_max = math.radians(arm.max_angular_speed_deg_s)
        self._w_acc = math.radians(arm.max_angular_accel_deg_s2)

    def _skin_sample_positions_mm(self, side: int) -> tuple[np.ndarray, np.ndarray]:
        """Sample points of one pad's skin in tool coordinates: (along x, across z) in mm."""
        m, d = self._model, self._data
        gid = self._skin_geoms[side]
        mesh = int(m.geom_dataid[gid])
        start, count = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
        verts = m.mesh_vert[start : start + count]
        world = d.geom_xpos[gid] + verts @ d.geom_xmat[gid].reshape(3, 3).T
        tool_r = d.xmat[self._tool_body].reshape(3, 3)
        local = (world - d.xpos[self._tool_body]) @ tool_r
        return local[:, 0] * 1e3, local[:, 2] * 1e3

    # ------------------------------------------------------------------ helpers
    def closing_for_force(self, force_n: float) -> int:
        """The closing value g whose servo target gives about ``force_n`` of grip force
        on the current object (contact position + force / servo stiffness)."""
        g = self.config.gripper
        contact_mm = g.stroke_mm - self.object.thickness_mm
        target_mm = contact_mm + force_n / g.servo_stiffness_n_m * 1e3
        return int(np.clip(round(target_mm / g.mm_per_count), 0, 255))

    def _speed_m_s(self, setting: int) -> float:
        g = self.config.gripper
        return (g.speed_min_mm_s + (g.speed_max_mm_s - g.speed_min_mm_s) * setting / 255.0) * 1e-3

    def _force_n(self, setting: int) -> float:
        g = self.config.gripper
        return g.force_min_n + (g.force_max_n - g.force_min_n) * setting / 255.0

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
        cfg = self.config
        rng = np.random.default_rng(seed)
        self._rng = rng
        rz = cfg.randomization
        base = conditions.get("object", cfg.object)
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
        rel_angle = object_angle_deg + (
            rng.uniform(-rz.initial_angle_deg, rz.initial_angle_deg)
            if rz.initial_angle_deg
            else 0.0
        )
        self.object = obj
        self._compile(obj)
        m, d = self._model, self._data

        # Sensors of this episode: fixed gains / dead taxels drawn from the seed.
        mujoco.mj_forward(m, d)
        self._taxels = []
        for side in (0, 1):
            along, across = self._skin_sample_positions_mm(side)
            self._taxels.append(TaxelArray(cfg.tactile, along, across, rng))
        self._dynamic = [DynamicSensor(cfg.dynamic), DynamicSensor(cfg.dynamic)]
        self._last_depth = [np.zeros(self._n_samples), np.zeros(self._n_samples)]

        # Arm state: position (3) and angle (rad), with velocities.
        # (the tool body sits at the home position; the slide joints are offsets from it)
        self._arm_pos = [0.0, 0.0, 0.0]
        self._arm_vel = [0.0, 0.0, 0.0]
        self._arm_angle = math.radians(ee_angle_deg)
        self._arm_rate = 0.0
        self._arm_target_pos = list(self._arm_pos)
        self._arm_target_angle = self._arm_angle

        # Gripper: fingers just short of contact, servo reference at contact.
        g = cfg.gripper
        contact_gap_m = (g.stroke_mm - obj.thickness_mm) * 1e-3 / 2
        for q in self._qfinger:
            d.qpos[q] = max(contact_gap_m - 0.0003, 0.0)
        self._grip_ref_m = 2 * contact_gap_m
        hold = self.closing_for_force(cfg.hold_force_n) if grip_position is None else grip_position
        self._grip_settings = {"position": int(hold), "speed": 255, "force": 255}
        self._apply_force_limit()
        self._pending: collections.deque = collections.deque()

        # Object: grasp point at the TCP, at angle a + rel.
        self._grasp_local = np.array([-obj.grasp_offset_mm * 1e-3, 0.0, 0.0])
        self._set_arm_state()
        self._place_object(math.radians(ee_angle_deg + rel_angle))
        mujoco.mj_forward(m, d)

        # Form the grasp with the object held in place, then let go and settle.
        self._pinned_pose = (d.qpos[self._qadr["object"] : self._qadr["object"] + 7].copy(),)
        self._time0 = 0.0
        self._angle_prev = ee_angle_deg + rel_angle
        self._accel_prev = self._angle_prev
        self._force_prev = np.zeros(2)
        self._no_contact_s = 0.0
        self._dropped = False
        self._imu_vel_prev = np.zeros(3)
        for _ in range(20):
            self._advance(pinned=True)
        for _ in range(10):
            self._advance(pinned=False)
        self._time0 = d.time
        self._force_prev = self._frame_force.copy()
        self._slip_ref = self._grasp_in_tool()
        self._slip_prev = np.zeros(2)
        self._slip_speed = 0.0
        self._obs_buffer: collections.deque = collections.deque(maxlen=cfg.sensing_delay_steps + 1)
        obs = self._observe()
        for _ in range(cfg.sensing_delay_steps + 1):
            self._obs_buffer.append(obs)
        return obs

    def _place_object(self, theta: float) -> None:
        d = self._data
        tool_pos = d.xpos[self._tool_body].copy()
        axis = np.array([math.sin(theta), 0.0, math.cos(theta)])
        com = tool_pos - axis * self._grasp_local[0]  # grasp point at the TCP
        half = (theta - math.pi / 2) / 2  # local x -> axis: rotation about y by theta - 90 deg
        quat = np.array([math.cos(half), 0.0, math.sin(half), 0.0])
        q = self._qadr["object"]
        d.qpos[q : q + 3] = com
        d.qpos[q + 3 : q + 7] = quat
        d.qvel[self._dadr["object"] : self._dadr["object"] + 6] = 0.0

    def _set_arm_state(self) -> None:
        """Prescribe the arm joints (x, y, z, a): the arm follows its trajectory exactly."""
        d = self._data
        d.qpos[0:3] = self._arm_pos
        d.qpos[3] = self._arm_angle
        d.qvel[0:3] = self._arm_vel
        d.qvel[3] = self._arm_rate

    def _apply_force_limit(self) -> None:
        f = self._force_n(self._grip_settings["force"])
        self._model.actuator_forcerange[self._act] = (-f, f)

    def _apply_command(self, cmd: PivotCommand) -> None:
        changed_force = False
        if cmd.grip_position is not None:
            self._grip_settings["position"] = int(cmd.grip_position)
        if cmd.grip_speed is not None:
            self._grip_settings["speed"] = int(cmd.grip_speed)
        if cmd.grip_force is not None:
            self._grip_settings["force"] = int(cmd.grip_force)
            changed_force = True
        if cmd.ee_angle_deg is not None:
            self._arm_target_angle = math.radians(cmd.ee_angle_deg)
        if cmd.ee_position_m is not None:
            home = self.config.arm.home_position_m
            self._arm_target_pos = [
                float(p - h) for p, h in zip(cmd.ee_position_m, home, strict=True)
            ]
        if changed_force:
            self._apply_force_limit()

    # ------------------------------------------------------------------ stepping
    def step(self, command: PivotCommand | None = None) -> PivotObservation:
        if command is not None:
            if not isinstance(command, PivotCommand):
                raise TypeError(f"command must be a PivotCommand, got {type(command).__name__}")
            self._pending.append((self._data.time + self.config.gripper.command_latency_s, command))
        self._advance(pinned=False)
        self._obs_buffer.append(self._observe())
        return self._obs_buffer[0]

    def _advance(self, pinned: bool) -> None:
        """One control period: the physics sub-steps, with the arm and servo references.

        Sensors (the costly tactile rendering) are computed on the last sub-step only;
        the pads' normal forces are averaged over every sub-step, which removes the blank
        frames that finger bounce during fast sliding would otherwise cause.
        """
        m, d, cfg = self._model, self._data, self.config
        dt = m.opt.timestep
        n_sub = self._n_sub
        arm = cfg.arm
        force_l = force_r = 0.0
        grip_speed = self._speed_m_s(self._grip_settings["speed"])
        for k in range(n_sub):
            while self._pending and self._pending[0][0] <= d.time + 1e-12:
                self._apply_command(self._pending.popleft()[1])
                grip_speed = self._speed_m_s(self._grip_settings["speed"])
            target = self._grip_settings["position"] * cfg.gripper.mm_per_count * 1e-3
            step = grip_speed * dt
            self._grip_ref_m += max(-step, min(step, target - self._grip_ref_m))
            d.ctrl[self._act] = self._grip_ref_m
            if self._arm_moving():
                self._arm_angle, self._arm_rate = _rate_limited(
                    self._arm_angle,
                    self._arm_rate,
                    self._arm_target_angle,
                    self._w_max,
                    self._w_acc,
                    dt,
                )
                for i in range(3):
                    self._arm_pos[i], self._arm_vel[i] = _rate_limited(
                        self._arm_pos[i],
                        self._arm_vel[i],
                        self._arm_target_pos[i],
                        arm.max_linear_speed_m_s,
                        arm.max_linear_accel_m_s2,
                        dt,
                    )
            self._set_arm_state()
            if pinned:
                self._pin_object()
            if k == n_sub - 1:
                m.opt.disableflags &= ~self._sensor_flag
            else:
                m.opt.disableflags |= self._sensor_flag
            mujoco.mj_step(m, d)
            f_l, f_r = self._pad_normal_forces()
            force_l += f_l
            force_r += f_r
        if pinned:
            self._pin_object()
        self._frame_force = np.array([force_l, force_r]) / n_sub

    def _arm_moving(self) -> bool:
        return (
            self._arm_rate != 0.0
            or self._arm_angle != self._arm_target_angle
            or self._arm_vel != [0.0, 0.0, 0.0]
            or self._arm_pos != self._arm_target_pos
        )

    def _pad_normal_forces(self) -> tuple[float, float]:
        """Normal force (N) between each pad and the object, from the solver's forces."""
        d = self._data
        ncon = d.ncon
        if ncon == 0:
            return 0.0, 0.0
        contact = d.contact
        pairs = contact.geom[:ncon].tolist()
        if self._elliptic:  # the first row of an elliptic contact is its normal force
            efc = d.efc_force
            normals = [efc[a] for a in contact.efc_address[:ncon].tolist()]
        else:
            buf = np.zeros(6)
            normals = []
            for i in range(ncon):
                mujoco.mj_contactForce(self._model, d, i, buf)
                normals.append(buf[0])
        left = right = 0.0
        pad_l, pad_r, obj = self._pad_geoms[0], self._pad_geoms[1], self._obj_geom
        for (g1, g2), fn in zip(pairs, normals, strict=True):
            other = g2 if g1 == obj else g1 if g2 == obj else -1
            if other == pad_l:
                left += fn
            elif other == pad_r:
                right += fn
        return left, right

    def _pin_object(self) -> None:
        """Hold the object at its initial pose relative to the tool (grasp formation)."""
        d = self._data
        q = self._qadr["object"]
        d.qpos[q : q + 7] = self._pinned_pose[0]
        d.qvel[self._dadr["object"] : self._dadr["object"] + 6] = 0.0

    # ------------------------------------------------------------------ reading
    def _grasp_in_tool(self) -> np.ndarray:
        d = self._data
        r_obj = d.xmat[self._obj_body].reshape(3, 3)
        p = d.xpos[self._obj_body] + r_obj @ self._grasp_local
        r_tool = d.xmat[self._tool_body].reshape(3, 3)
        local = (p - d.xpos[self._tool_body]) @ r_tool
        return np.array([local[0], local[2]]) * 1e3

    def _observe(self) -> PivotObservation:
        d, cfg, rng = self._data, self.config, self._rng
        n = self._n_samples
        taxels = np.empty((2, cfg.tactile.rows, cfg.tactile.cols))
        dyn = np.empty(2)
        force = self._frame_force
        force_rate = (force - self._force_prev) / CONTROL_DT_S
        self._force_prev = force.copy()
        sensordata = d.sensordata
        for side, name in enumerate(("skin_left", "skin_right")):
            adr = self._adr[name][0]
            depth = sensordata[adr : adr + n]
            if depth.any():
                self._last_depth[side] = depth.copy()
            elif force[side] > 0.0:
                # The pad bounced off at the instant of the sample but carried load during
                # the frame: the elastomer still shows the last footprint.
                depth = self._last_depth[side]
            ideal = self._taxels[side].ideal_image(depth, float(force[side]))
            taxels[side] = self._taxels[side].read(ideal, rng)
            load = depth.sum()
            if load > 0.0 and force[side] > 0.05:
                speed = np.hypot(
                    sensordata[adr + n : adr + 2 * n], sensordata[adr + 2 * n : adr + 3 * n]
                )
                slip = float(depth @ speed / load) * 1e3
            else:
                slip = 0.0
            dyn[side] = self._dynamic[side].update(slip, float(force_rate[side]), CONTROL_DT_S, rng)
        accel = self._accelerometer()
        if cfg.accel_noise_m_s2 > 0.0:
            accel += cfg.accel_noise_m_s2 * rng.standard_normal(3)
        self._accel_reading = accel
        closing = (
            (d.qpos[self._qfinger[0]] + d.qpos[self._qfinger[1]]) * 1e3 / cfg.gripper.mm_per_count
        )
        self._update_truth(force)
        return PivotObservation(
            time_s=round(d.time - self._time0, 9),
            taxels_kpa=taxels,
            dynamic=dyn,
            ee_angle_deg=math.degrees(self._arm_angle),
            grip_closing=float(closing),
            accelerometer_m_s2=accel,
        )

    def _site_velocity(self) -> np.ndarray:
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self._model, self._data, mujoco.mjtObj.mjOBJ_SITE, self._imu_site, vel, 0
        )
        return vel[3:]

    def _accelerometer(self) -> np.ndarray:
        """Specific force at the IMU in the object frame, averaged over the control period.

        An accelerometer sampled at 100 Hz integrates over its sample interval (its output
        data rate filter); the velocity change over the period is exactly that average, and
        it keeps contact impulses of single physics steps out of the labels.
        """
        d = self._data
        v = self._site_velocity()
        accel_world = (v - self._imu_vel_prev) / CONTROL_DT_S - self._model.opt.gravity
        self._imu_vel_prev = v
        return accel_world @ d.site_xmat[self._imu_site].reshape(3, 3)

    def _update_truth(self, force: np.ndarray) -> None:
        d = self._data
        x_axis = d.xmat[self._obj_body].reshape(3, 3)[:, 0]
        self._angle_prev = unwrap_deg(
            math.degrees(math.atan2(x_axis[0], x_axis[2])), self._angle_prev
        )
        self._accel_prev = unwrap_deg(accel_angle_deg(self._accel_reading), self._accel_prev)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self._model, d, mujoco.mjtObj.mjOBJ_BODY, self._obj_body, vel, 0)
        self._ang_vel = math.degrees(vel[1])
        grasp = self._grasp_in_tool()  # the grasped point in the pad plane (mm)
        slip = grasp - self._slip_ref
        self._slip_speed = float(np.linalg.norm(slip - self._slip_prev)) / CONTROL_DT_S
        self._slip_prev = slip
        if force.max() < 0.01:
            self._no_contact_s += CONTROL_DT_S
        else:
            self._no_contact_s = 0.0
        far = float(np.linalg.norm(slip)) > self.config.drop_distance_mm
        if self._no_contact_s >= 0.1 or far:
            self._dropped = True

    def ground_truth(self) -> PivotGroundTruth:
        d = self._data
        return PivotGroundTruth(
            time_s=round(d.time - self._time0, 9),
            angle_deg=self._angle_prev,
            angular_velocity_deg_s=self._ang_vel,
            accel_angle_deg=self._accel_prev,
            slip_mm=self._slip_prev.copy(),
            slip_speed_mm_s=self._slip_speed,
            normal_force_n=self._frame_force.copy(),
            dropped=self._dropped,
        )

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model of the current episode (for viewers and benchmarks)."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        return self._data
