"""The drop guard: translational slip seen by touch, before the object leaves the fingers.

A pivot turns the object about the grasp; a drop starts as a slide along the pads. The
dynamic channels respond to the load-weighted sliding speed of the footprint and to changes of the normal force
(:class:`~slipkit.pivot.sensors.tactile.DynamicSensorConfig`: about 1 a.u. per mm/s of
sliding, ``force_rate_gain`` a.u. per N/s): a pure rotation at ``omega`` slides the
footprint at about ``omega`` times its mean distance from the turning point, a few
millimetres, so it explains at most ``rotation_mm * omega`` of the reading; a grip change
explains ``force_rate_gain`` times the normal force's rate, which the static arrays
measure (a pad's force is its pressures times the taxel area). What neither explains is
translation: its integral over time estimates how far the object has slid along the pads.
:class:`DropGuard` reports a drop risk when that slide exceeds ``max_slide_mm`` (the
object would leave the fingers a few centimetres later) or when the excess stays above
``threshold`` in ``min_frames_over`` of the last ``frames`` frames (a fast slide); the protocol then re-closes
at once. Only
touch (the dynamic channels and the touch estimate's speed) is read; no MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate
from slipkit.pivot.control.estimation import taxel_coordinates_mm

__all__ = ["DropGuardConfig", "DropGuard", "footprint_radius_mm"]


@dataclass(frozen=True)
class DropGuardConfig:
    """When the sliding the dynamic channels feel is more than the rotation explains."""

    enabled: bool = param(True, doc="Re-close when touch sees translational slip.")
    rotation_gain: float = param(
        0.8,
        ge=0.0,
        le=10.0,
        doc="Dynamic reading (a.u., ~mm/s) explained per rad/s of the touch-seen rotation "
        "and per mm of the footprint's mean radius (pure pivots of the default bar read "
        "0.4-0.85 of it: the turning point is not the pressure centroid).",
    )
    threshold: float = param(
        25.0,
        ge=0.0,
        le=1e4,
        doc="Unexplained dynamic reading (a.u., ~mm/s of translational slip) that counts "
        "as a fast slide ...",
    )
    frames: int = param(
        3, ge=1, le=100, doc="... in at least min_frames_over of the last this many frames ..."
    )
    min_frames_over: int = param(
        2,
        ge=1,
        le=100,
        doc="... frames (a light grip's contact chatters, so a fast slide can read high and "
        "low in turn; at least frames = min_frames_over: every frame in a row).",
    )
    noise_floor: float = param(
        3.0,
        ge=0.0,
        le=1e4,
        doc="Unexplained reading below this is noise and not integrated into the slide.",
    )
    max_slide_mm: float = param(
        3.0,
        unit="mm",
        gt=0.0,
        le=1e3,
        doc="Estimated slide along the pads (the integral of the unexplained reading) that "
        "counts as a drop risk: the shortest objects of the distribution leave the pad "
        "after 5-12 mm, and the estimate reads low during fast pivots (the rotation term "
        "is an upper bound).",
    )
    max_total_slide_mm: float = param(
        12.0,
        unit="mm",
        gt=0.0,
        le=1e3,
        doc="Estimated slide summed over the trial's slips (a correction starts a new "
        "phase: max_slide_mm counts per phase) that counts as a drop risk.",
    )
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


def footprint_radius_mm(
    taxels_kpa: np.ndarray, pitch_mm: float = 5.0, floor_kpa: float = 1.0
) -> float:
    """The load-weighted mean distance (mm) of the footprint from its pressure centroid,
    both pads summed (nan without contact)."""
    img = np.asarray(taxels_kpa, dtype=float)
    if img.ndim == 3:
        img = img.sum(axis=0)
    w = np.where(np.isfinite(img) & (img > floor_kpa), img, 0.0)
    total = w.sum()
    if total <= 0.0:
        return math.nan
    along, across = taxel_coordinates_mm(img.shape[0], img.shape[1], pitch_mm)
    ca, cc = (w * along).sum() / total, (w * across).sum() / total
    return float((w * np.hypot(along - ca, across - cc)).sum() / total)


class DropGuard:
    """Stateful: :meth:`update` once per frame while the object may slip."""

    def __init__(self, config: DropGuardConfig | None = None) -> None:
        self.config = config or DropGuardConfig()
        self.reset()

    def reset(self) -> None:
        self.total_slide_mm = 0.0
        self.new_phase()

    @property
    def spent(self) -> bool:
        """The trial's slide budget is used up: no further slip should be started."""
        return self.total_slide_mm > self.config.max_total_slide_mm

    def new_phase(self) -> None:
        """A new slip of the same trial (a correction): the phase's slide starts at 0, the
        trial's total goes on."""
        self._over: list[bool] = []
        self.excess = 0.0
        self.slide_mm = 0.0
        self._last_t = math.nan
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
        radius_mm: float,
        t: float = math.nan,
        pressure_sum_kpa: float = math.nan,
    ) -> str:
        """The drop risk's reason, or "" (``dynamic``: the pads' mean reading;
        ``radius_mm``: the footprint's mean radius; ``pressure_sum_kpa``: both static
        arrays' sum at time ``t``)."""
        c = self.config
        if not c.enabled or not math.isfinite(dynamic):
            return ""
        speed = abs(touch_speed_deg_s) if math.isfinite(touch_speed_deg_s) else 0.0
        radius = radius_mm if math.isfinite(radius_mm) else 0.0
        rate = 0.0
        if math.isfinite(t) and math.isfinite(pressure_sum_kpa):
            rate = self._force_rate(t, pressure_sum_kpa)
        rotation = c.rotation_gain * radius * math.radians(speed)
        self.excess = dynamic - rotation - c.force_rate_gain * rate
        self._over = [*self._over, self.excess > c.threshold][-c.frames :]
        dt = t - self._last_t if math.isfinite(t) and math.isfinite(self._last_t) else 0.0
        self._last_t = t
        if self.excess > c.noise_floor and 0.0 < dt < 0.1:
            self.slide_mm += self.excess * dt
            self.total_slide_mm += self.excess * dt
        if sum(self._over) >= min(c.min_frames_over, c.frames):
            return (
                f"drop risk: the dynamic channels feel {dynamic:.1f} a.u. of sliding, "
                f"{self.excess:.1f} more than the {speed:.0f} deg/s rotation touch sees"
            )
        if self.slide_mm > c.max_slide_mm or self.total_slide_mm > c.max_total_slide_mm:
            return (
                f"drop risk: about {self.slide_mm:.1f} mm of slide along the pads that the "
                f"touch-seen rotation does not explain ({self.total_slide_mm:.1f} mm in the "
                "trial)"
            )
        return ""
