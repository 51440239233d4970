"""Object-mounted accelerometer: the paper's label source."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["accel_angle_deg", "unwrap_deg"]


def accel_angle_deg(specific_force_local: np.ndarray) -> float:
    """Angle of the object's long axis from the vertical, from a 3-axis accelerometer.

    The accelerometer is aligned with the object frame (x = long axis towards the centre
    of mass from the grasp point, z = in-plane width, y = grasp axis). At rest it reads
    the reaction to gravity, +g straight up, so ``f_x = g cos(theta)`` and
    ``f_z = g sin(theta)``: the angle with respect to the floor is ``atan2(f_z, f_x)``,
    in (-180, 180]. This is the mapping the paper uses for its labels; during fast
    rotation the centripetal acceleration biases it, as on the real object.
    """
    fx, _, fz = specific_force_local
    return math.degrees(math.atan2(float(fz), float(fx)))


def unwrap_deg(angle_deg: float, previous_deg: float) -> float:
    """The representative of ``angle_deg`` (mod 360) nearest to ``previous_deg``."""
    return previous_deg + ((angle_deg - previous_deg + 180.0) % 360.0) - 180.0
