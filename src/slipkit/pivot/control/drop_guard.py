"""The drop guard: translational slip seen by touch, before the object leaves the fingers.

A pivot turns the object about the grasp; a drop starts as a slide along the pads. The
dynamic channels respond to the load-weighted sliding speed of the footprint and to changes of the normal force
(:class:`~slipkit.pivot.sensors.tactile.DynamicSensorConfig`: about 1 a.u. per mm/s of
sliding, ``force_rate_gain`` a.u. per N/s): a pure rotation at ``omega`` slides the
footprint at about ``omega`` times its mean distance from the turning point, a few
millimetres, so it explains at most ``rotation_mm * omega`` of the reading; a grip change
explains ``force_rate_gain`` times the normal force's rate, which the static arrays
measure (a pad's force is its pressures times the taxel area). What neither explains is
translation. :class:`DropGuard` reports a drop risk when that excess stays above
``threshold`` for ``frames`` frames in a row; the protocol then re-closes at once. Only
touch (the dynamic channels and the touch estimate's speed) is read; no MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from slipkit.core.config import param, validate

__all__ = ["DropGuardConfig", "DropGuard"]


@dataclass(frozen=True)
class DropGuardConfig:
    """When the sliding the dynamic channels feel is more than the rotation explains."""

    enabled: bool = param(True, doc="Re-close when touch sees translational slip.")
    rotation_mm: float = param(
        12.0,
        unit="mm",
        ge=0.0,
        le=100.0,
        doc="Dynamic reading (a.u., ~mm/s) explained per rad/s of the touch-seen rotation: "
        "an upper bound of the footprint's mean distance from the turning point.",
    )
    threshold: float = param(
        15.0,
        ge=0.0,
        le=1e4,
        doc="Unexplained dynamic reading (a.u., ~mm/s of translational slip) that counts "
        "as a drop risk.",
    )
    frames: int = param(3, ge=1, le=100, doc="... for this many frames in a row.")
    force_rate_gain: float = param(
        0.05,
        ge=0.0,
        le=10.0,
        doc="The dynamic channel's response to the normal force's rate (a.u. per N/s): "
        "the sensor's calibration.",
    )
    taxel_area_mm2: float = param(
        25.0, unit="mm^2", gt=0.0, le=1e4, doc="One taxel's area (pitch squared)."
    )

    def __post_init__(self) -> None:
        validate(self)


class DropGuard:
    """Stateful: :meth:`update` once per frame while the object may slip."""

    def __init__(self, config: DropGuardConfig | None = None) -> None:
        self.config = config or DropGuardConfig()
        self.reset()

    def reset(self) -> None:
        self._over = 0
        self.excess = 0.0
        self._forces: list[tuple[float, float]] = []

    def _force_rate(self, t: float, pressure_sum_kpa: float) -> float:
        """The largest normal-force rate (N/s, per pad) over the last three frames: the
        dynamic channel's low-pass filter carries a grip change over a few frames."""
        force = pressure_sum_kpa / 2.0 * self.config.taxel_area_mm2 * 1e-3  # kPa mm^2 -> N
        self._forces = [*self._forces[-3:], (t, force)]
        rates = [
            abs(f1 - f0) / (t1 - t0)
            for (t0, f0), (t1, f1) in zip(self._forces[:-1], self._forces[1:], strict=True)
            if t1 > t0
        ]
        return max(rates, default=0.0)

    def update(
        self,
        dynamic: float,
        touch_speed_deg_s: float,
        t: float = math.nan,
        pressure_sum_kpa: float = math.nan,
    ) -> str:
        """The drop risk's reason, or "" (``dynamic``: the pads' mean reading;
        ``pressure_sum_kpa``: both static arrays' sum at time ``t``)."""
        c = self.config
        if not c.enabled or not math.isfinite(dynamic):
            return ""
        speed = abs(touch_speed_deg_s) if math.isfinite(touch_speed_deg_s) else 0.0
        rate = 0.0
        if math.isfinite(t) and math.isfinite(pressure_sum_kpa):
            rate = self._force_rate(t, pressure_sum_kpa)
        self.excess = dynamic - c.rotation_mm * math.radians(speed) - c.force_rate_gain * rate
        self._over = self._over + 1 if self.excess > c.threshold else 0
        if self._over < c.frames:
            return ""
        return (
            f"drop risk: the dynamic channels feel {dynamic:.1f} a.u. of sliding, "
            f"{self.excess:.1f} more than the {speed:.0f} deg/s rotation touch sees"
        )
