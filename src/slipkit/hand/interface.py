"""The hand's commands, observations and constants, without MuJoCo (paper 001).

Controllers and hardware backends import these; the simulated world in
:mod:`slipkit.hand.world` produces and consumes them. Sensor index ``i`` of a finger runs
over the proximal link first (``0 .. N_PROXIMAL - 1``, palm to joint), then the distal link
(joint to tip).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError

__all__ = [
    "N_FINGERS",
    "N_PROXIMAL",
    "N_DISTAL",
    "N_SENSORS",
    "GRASP_FINGERS",
    "CONTROL_DT_S",
    "MOTOR_MAX_RAD",
    "PRESHAPE_MAX_RAD",
    "HandCommand",
    "HandObservation",
    "HandGroundTruth",
]

#: Fingers of the hand: 0 and 1 on the pre-shape joint, 2 the thumb opposite them.
N_FINGERS = 3
#: Barometers on each finger's proximal link.
N_PROXIMAL = 5
#: Barometers on each finger's distal link.
N_DISTAL = 4
#: Barometers per finger (proximal, then distal).
N_SENSORS = N_PROXIMAL + N_DISTAL
#: The two opposing fingers used for grasps (the paper's two working fingers).
GRASP_FINGERS = (0, 2)
#: Default control and sensor period, s (250 Hz, the paper's sampling rate).
CONTROL_DT_S = 0.004
#: Largest motor position a command may ask for, rad (0 = open).
MOTOR_MAX_RAD = 10.0
#: Largest pre-shape angle a command may ask for, rad.
PRESHAPE_MAX_RAD = 1.57


@dataclass(frozen=True)
class HandCommand:
    """One command. ``None`` leaves a setting unchanged.

    motor_position_rad: target motor positions of fingers 0, 1, 2 (0 = open); the motors
        move towards them at their speed limit.
    preshape_rad: target of the pre-shape joint (fingers 0 and 1 about x), 0..1.57.
    play_movement: start replaying the movement file. Until then the object is held in
        place (the grasp forms on it); from then on it is free and rests on a table below
        it (which touches only the object), so a weak grasp leaves it behind on the table
        while the hand lifts, as on a real robot.
    """

    motor_position_rad: tuple[float, float, float] | None = None
    preshape_rad: float | None = None
    play_movement: bool = False

    def __post_init__(self) -> None:
        if self.motor_position_rad is not None and (
            len(self.motor_position_rad) != N_FINGERS
            or not all(
                math.isfinite(v) and 0.0 <= v <= MOTOR_MAX_RAD for v in self.motor_position_rad
            )
        ):
            raise ConfigError(
                f"motor_position_rad = {self.motor_position_rad!r}: need 3 values in [0, 10] rad"
            )
        if self.preshape_rad is not None and not (
            math.isfinite(self.preshape_rad) and 0.0 <= self.preshape_rad <= PRESHAPE_MAX_RAD
        ):
            raise ConfigError(f"preshape_rad = {self.preshape_rad!r} is out of range: [0, 1.57]")


@dataclass(frozen=True)
class HandObservation:
    """What the hand and arm report in one control period.

    pressure: (3, 9) integer barometer values per finger, proximal 0..4 (palm to joint),
        then distal 5..8 (joint to tip).
    motor_load_n: (3,) tendon tension per finger (the motor's load), N.
    motor_position_rad: (3,) measured motor positions.
    proximal_angle_rad: (3,) proximal joint encoders (0 = open, positive = closing).
    arm_position_m / arm_roll_deg: the arm's (replayed) hand pose; arm_moving: the arm is
        between two different waypoints.
    """

    time_s: float
    pressure: np.ndarray
    motor_load_n: np.ndarray
    motor_position_rad: np.ndarray
    preshape_rad: float
    arm_position_m: np.ndarray
    arm_roll_deg: float
    arm_moving: bool
    playing: bool
    proximal_angle_rad: np.ndarray | None = None


@dataclass(frozen=True)
class HandGroundTruth:
    """Simulator knowledge, for labels and metrics only (never for control)."""

    time_s: float
    object_in_hand_mm: np.ndarray
    slip_mm: float
    slip_speed_mm_s: float
    slipping: bool
    grip_force_n: np.ndarray
    tangential_load_n: float
    pull_n: float
    in_contact: bool
    dropped: bool
    contact_along_mm: np.ndarray
    contact_to_sensor_mm: np.ndarray
    #: compression of a deformable object (+y skin, -y skin), mm; zeros when rigid
    compression_mm: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
