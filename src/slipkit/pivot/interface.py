"""The pivot task's commands and observations, without MuJoCo.

Controllers and hardware backends import these types; the simulated world in
:mod:`slipkit.pivot.world` produces and consumes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from slipkit.core.config import ConfigError

__all__ = [
    "N_PADS",
    "TAXEL_ROWS",
    "TAXEL_COLS",
    "N_TAXELS",
    "CONTROL_DT_S",
    "CLOSING_OPEN",
    "CLOSING_MAX",
    "PivotCommand",
    "PivotObservation",
    "PivotGroundTruth",
    "FEATURE_NAMES",
]

#: Tactile pads: the left finger's, then the right finger's.
N_PADS = 2
#: Taxel rows per pad (along the finger).
TAXEL_ROWS = 7
#: Taxel columns per pad (across the finger).
TAXEL_COLS = 4
#: Static taxels over both pads (the paper's ``s``).
N_TAXELS = N_PADS * TAXEL_ROWS * TAXEL_COLS
#: Control and sensor period, s (the paper's 100 Hz).
CONTROL_DT_S = 0.01
#: Gripper closing value of the fully open gripper (Robotiq register counts).
CLOSING_OPEN = 0
#: Largest gripper register value: closing position, speed and force all run 0..255.
CLOSING_MAX = 255


@dataclass(frozen=True)
class PivotCommand:
    """One command, Robotiq register style. ``None`` leaves a setting unchanged.

    grip_position: closing value g, 0 (open) .. 255 (closed).
    grip_speed / grip_force: 0..255, mapped to the gripper's speed and force ranges.
    ee_angle_deg: target end-effector angle ``a``; ee_position_m: target tool position.
    """

    grip_position: int | None = None
    grip_speed: int | None = None
    grip_force: int | None = None
    ee_angle_deg: float | None = None
    ee_position_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("grip_position", "grip_speed", "grip_force"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not CLOSING_OPEN <= v <= CLOSING_MAX):
                raise ConfigError(
                    f"{name} = {v!r} is out of range: allowed [{CLOSING_OPEN}, {CLOSING_MAX}]"
                )
        if self.ee_angle_deg is not None and not (
            math.isfinite(self.ee_angle_deg) and -360.0 <= self.ee_angle_deg <= 360.0
        ):
            raise ConfigError(
                f"ee_angle_deg = {self.ee_angle_deg!r} is out of range: allowed [-360, 360] deg"
            )
        if self.ee_position_m is not None and (
            len(self.ee_position_m) != 3
            or not all(math.isfinite(v) and abs(v) <= 3.0 for v in self.ee_position_m)
        ):
            raise ConfigError(f"ee_position_m = {self.ee_position_m!r}: need 3 values in [-3, 3] m")


#: The paper's input vector, in order: 56 static taxels, 2 dynamic values, a, g.
FEATURE_NAMES: tuple[str, ...] = tuple(
    f"static.{pad}.r{r}c{c}"
    for pad in ("left", "right")
    for r in range(TAXEL_ROWS)
    for c in range(TAXEL_COLS)
) + ("dynamic.left", "dynamic.right", "ee_angle_deg", "grip_closing")


@dataclass(frozen=True)
class PivotObservation:
    """What the robot senses in one 100 Hz frame (the paper's inputs, plus time and IMU).

    taxels_kpa: (2, rows, cols), left pad then right pad, pressures in kPa.
    dynamic: (2,), dynamic channel per finger (a.u.).
    ee_angle_deg: measured end-effector angle ``a``.
    grip_closing: measured finger position in gripper counts (0 open .. 255 closed).
    accelerometer_m_s2: raw reading of the object's accelerometer (object frame).
    tool_position_m / tool_velocity_m_s / tool_accel_m_s2: the arm's own TCP state, as the
    arm reports it (m, m/s, m/s^2; the velocity's change over the last frame; the simulated
    world's position is counted from the arm's home, hardware's is the base frame's);
    velocity and acceleration are zeros while the arm does not move.
    """

    time_s: float
    taxels_kpa: np.ndarray
    dynamic: np.ndarray
    ee_angle_deg: float
    grip_closing: float
    accelerometer_m_s2: np.ndarray
    tool_position_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tool_velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tool_accel_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def paper_inputs(self) -> np.ndarray:
        """The 60-vector (s, d, a, g) of the paper's equation (1), float32."""
        return np.concatenate(
            [self.taxels_kpa.ravel(), self.dynamic, [self.ee_angle_deg, self.grip_closing]]
        ).astype(np.float32)


@dataclass(frozen=True)
class PivotGroundTruth:
    """Simulator knowledge, for labels and metrics only (never for control)."""

    time_s: float
    angle_deg: float
    angular_velocity_deg_s: float
    accel_angle_deg: float
    slip_mm: np.ndarray
    slip_speed_mm_s: float
    normal_force_n: np.ndarray
    dropped: bool
