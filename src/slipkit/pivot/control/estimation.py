"""Estimating the object's in-plane angle from the two static 4x7 images alone.

The bar's footprint is a stripe on each pad; the principal axis of the pressure
distribution gives its direction in the tool frame, modulo 180 degrees (theta and
theta + 180 give the same image). Adding the end-effector angle ``a`` turns it into an
angle with respect to the floor, and :class:`TactileAngleTracker` resolves the 180-degree
ambiguity from history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate

__all__ = [
    "TrackingFilter",
    "taxel_coordinates_mm",
    "principal_axis_deg",
    "StripeTemplateMatcher",
    "TactileAngleTracker",
]


def taxel_coordinates_mm(rows: int, cols: int, pitch_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Taxel centres (along the finger, across it, up = positive), pad centre = 0."""
    along = (np.arange(rows) + 0.5) * pitch_mm - rows * pitch_mm / 2
    across = cols * pitch_mm / 2 - (np.arange(cols) + 0.5) * pitch_mm
    a, c = np.meshgrid(along, across, indexing="ij")
    return a, c


def principal_axis_deg(
    images_kpa: np.ndarray, pitch_mm: float = 5.0, threshold_kpa: float = 1.0
) -> tuple[float, float]:
    """Direction of the footprint's long axis in the tool frame, in [0, 180) degrees.

    Measured like ``theta`` (from the tool's up axis towards its approach axis).

    Args:
        images_kpa: (pads, rows, cols) or (rows, cols); pads are summed (same frame).
        pitch_mm: taxel spacing.
        threshold_kpa: pressures below this are treated as no contact (noise floor).

    Returns:
        (angle_deg, elongation): elongation = 1 - minor/major eigenvalue, in [0, 1];
        near 0 the direction is meaningless. Without contact: (nan, 0).
    """
    img = np.asarray(images_kpa, dtype=float)
    if img.ndim == 3:
        img = np.where(np.isfinite(img), img, 0.0).sum(axis=0)
    w = np.where(np.isfinite(img) & (img > threshold_kpa), img, 0.0)  # invalid taxels: no load
    total = w.sum()
    if total <= 0.0:
        return math.nan, 0.0
    along, across = taxel_coordinates_mm(img.shape[0], img.shape[1], pitch_mm)
    mx = (w * along).sum() / total
    mz = (w * across).sum() / total
    dx, dz = along - mx, across - mz
    cxx = (w * dx * dx).sum() / total
    czz = (w * dz * dz).sum() / total
    cxz = (w * dx * dz).sum() / total
    # Orientation of the major axis, measured from +z (up) towards +x (approach).
    angle = 0.5 * math.degrees(math.atan2(2.0 * cxz, czz - cxx))
    spread = math.hypot(czz - cxx, 2.0 * cxz)
    major = 0.5 * (cxx + czz + spread)
    minor = 0.5 * (cxx + czz - spread)
    elongation = 1.0 - minor / major if major > 0 else 0.0
    return angle % 180.0, elongation


class StripeTemplateMatcher:
    """Angle of a bar's footprint by matching the image against rendered stripes.

    A bar pressed flat on a pad leaves a stripe of roughly uniform pressure, cut off by the
    pad's edges wherever the bar runs off the pad. The principal axis of such a clipped
    stripe is biased towards the pad's axes; matching against a bank of stripes rendered
    through the same 4x7 taxel grid (angle x offset x width, each averaged over the taxel
    area) is not, because the clipping is part of every template.

    The bank holds ``len(widths) * 180/angle_step * (2*max_offset/offset_step + 1)``
    unit-norm templates; one match is a single matrix-vector product.
    """

    def __init__(
        self,
        rows: int = 7,
        cols: int = 4,
        pitch_mm: float = 5.0,
        widths_mm: tuple[float, ...] = (8.0, 12.0, 16.0, 20.0),
        angle_step_deg: float = 1.0,
        offset_step_mm: float = 1.0,
        max_offset_mm: float = 16.0,
        oversample: int = 8,
    ) -> None:
        self.rows, self.cols, self.pitch_mm = rows, cols, pitch_mm
        self.angles_deg = np.arange(0.0, 180.0, angle_step_deg)
        offsets = np.arange(-max_offset_mm, max_offset_mm + 1e-9, offset_step_mm)
        # Fine sample points inside every taxel, pad centre = 0 (along, across).
        sub = (np.arange(oversample) + 0.5) / oversample * pitch_mm
        along = (np.arange(rows)[:, None] * pitch_mm + sub[None, :]).ravel() - rows * pitch_mm / 2
        across = cols * pitch_mm / 2 - (np.arange(cols)[:, None] * pitch_mm + sub[None, :]).ravel()
        pa, pc = np.meshgrid(along, across, indexing="ij")  # (rows*os, cols*os)
        taxel_of = (np.arange(rows * oversample)[:, None] // oversample) * cols + (
            np.arange(cols * oversample)[None, :] // oversample
        )
        templates, labels = [], []
        for ang in self.angles_deg:
            t = math.radians(ang)
            # stripe direction (x, z) = (sin t, cos t); its normal (cos t, -sin t)
            dist = pa * math.cos(t) - pc * math.sin(t)
            for w in widths_mm:
                for rho in offsets:
                    inside = (np.abs(dist - rho) <= w / 2).astype(float)
                    cover = np.bincount(
                        taxel_of.ravel(), weights=inside.ravel(), minlength=rows * cols
                    )
                    norm = np.linalg.norm(cover)
                    if norm == 0.0:
                        continue
                    templates.append(cover / norm)
                    labels.append(ang)
        self._bank = np.asarray(templates, dtype=np.float32)
        self._labels = np.asarray(labels)
        # the bank is built angle by angle: where each angle's templates start
        self._starts = np.flatnonzero(np.r_[True, np.diff(self._labels) != 0])
        self.bin_angles_deg = self._labels[self._starts]

    def angle_scores(self, images_kpa: np.ndarray, threshold_kpa: float = 1.0) -> np.ndarray:
        """The best similarity per angle bin (:attr:`bin_angles_deg`), or an empty array
        without contact."""
        img = np.asarray(images_kpa, dtype=float)
        if img.ndim == 3:
            img = np.where(np.isfinite(img), img, 0.0).sum(axis=0)
        x = np.where(np.isfinite(img) & (img > threshold_kpa), img, 0.0).ravel()
        norm = np.linalg.norm(x)
        if norm == 0.0:
            return np.zeros(0)
        scores = self._bank @ (x / norm).astype(np.float32)
        return np.maximum.reduceat(scores, self._starts).astype(float)

    def match(self, images_kpa: np.ndarray, threshold_kpa: float = 1.0) -> tuple[float, float]:
        """(angle_deg in [0, 180), similarity in [0, 1]); (nan, 0) without contact."""
        img = np.asarray(images_kpa, dtype=float)
        if img.ndim == 3:
            img = np.where(np.isfinite(img), img, 0.0).sum(axis=0)
        x = np.where(np.isfinite(img) & (img > threshold_kpa), img, 0.0).ravel()
        norm = np.linalg.norm(x)
        if norm == 0.0:
            return math.nan, 0.0
        scores = self._bank @ (x / norm).astype(np.float32)
        best = int(np.argmax(scores))
        return float(self._labels[best]), float(scores[best])


@dataclass(frozen=True)
class TrackingFilter:
    """A temporal filter on the template match: each frame's per-angle similarities are a
    likelihood, ``exp(sharpness * (score - best))``, combined with a Gaussian prior around
    the angle predicted from the last estimate and its speed; the estimate is the
    posterior's mean near its peak (sub-degree). Images that fit many angles alike (a wide
    footprint covering the pad) then follow the prediction instead of jumping."""

    sharpness: float = param(
        300.0, gt=0.0, le=1e5, doc="Likelihood exponent per unit of cosine similarity."
    )
    prior_sigma_deg: float = param(
        1.5, unit="deg", gt=0.0, le=90.0, doc="Prior spread around the predicted angle."
    )
    speed_sigma: float = param(
        1.5,
        ge=0.0,
        le=10.0,
        doc="... plus this times the predicted change per frame (fast turns are less sure).",
    )
    speed_smoothing: float = param(
        0.7, ge=0.0, lt=1.0, doc="Exponential smoothing of the estimate's speed per frame."
    )
    window_bins: int = param(
        3, ge=0, le=30, doc="Posterior mean over this many angle bins each side of the peak."
    )

    def __post_init__(self) -> None:
        validate(self)


class TactileAngleTracker:
    """Continuous object angle w.r.t. the floor from touch, the arm angle and history.

    Each update estimates the footprint's direction (mod 180) in the tool frame, adds
    ``a`` and picks the representative nearest to the previous estimate; the first
    estimate is anchored on ``initial_deg`` (e.g. the known start of a demonstration).

    Args:
        initial_deg: the angle before the first update.
        estimator: a :class:`StripeTemplateMatcher` (default) or None for the principal axis.
        threshold_kpa: pressures below this count as no contact.
    """

    def __init__(
        self,
        initial_deg: float,
        estimator: StripeTemplateMatcher | None = None,
        pitch_mm: float = 5.0,
        threshold_kpa: float = 1.0,
        tracking: TrackingFilter | None = None,
    ) -> None:
        self.angle_deg = float(initial_deg)
        self.estimator = estimator
        self.pitch_mm = pitch_mm
        self.threshold_kpa = threshold_kpa
        self.tracking = tracking
        self.speed_deg_per_frame = 0.0

    def relative_angle(self, taxels_kpa: np.ndarray) -> float:
        """Footprint direction in the tool frame, [0, 180) deg, or nan without contact."""
        if self.estimator is not None:
            rel, score = self.estimator.match(taxels_kpa, self.threshold_kpa)
            return rel if score > 0.5 else math.nan
        rel, elongation = principal_axis_deg(taxels_kpa, self.pitch_mm, self.threshold_kpa)
        return rel if elongation >= 0.05 else math.nan

    def _tracked(self, taxels_kpa: np.ndarray, ee_angle_deg: float) -> float:
        """The filtered estimate (world frame) for one frame, or nan without contact."""
        f = self.tracking
        scores = self.estimator.angle_scores(taxels_kpa, self.threshold_kpa)
        if scores.size == 0 or float(np.max(scores)) <= 0.5:
            return math.nan
        predicted = self.angle_deg + self.speed_deg_per_frame - ee_angle_deg  # tool frame
        d = (self.estimator.bin_angles_deg - predicted + 90.0) % 180.0 - 90.0
        sigma = f.prior_sigma_deg + f.speed_sigma * abs(self.speed_deg_per_frame)
        log_post = f.sharpness * (scores - np.max(scores)) - 0.5 * (d / sigma) ** 2
        k = int(np.argmax(log_post))
        idx = np.arange(k - f.window_bins, k + f.window_bins + 1) % d.size
        w = np.exp(log_post[idx] - log_post[k])
        # unwrap the window's offsets around the peak's
        dk = d[k] + ((d[idx] - d[k] + 90.0) % 180.0 - 90.0)
        return predicted + float(np.sum(w * dk) / np.sum(w)) + ee_angle_deg

    def update(self, taxels_kpa: np.ndarray, ee_angle_deg: float) -> float:
        """One frame; NaN or inf taxels count as unloaded, a non-finite ``a`` keeps the
        last estimate."""
        if self.tracking is not None and self.estimator is not None:
            if not math.isfinite(ee_angle_deg):
                return self.angle_deg
            new = self._tracked(taxels_kpa, ee_angle_deg)
            if math.isnan(new):
                return self.angle_deg
            a = self.tracking.speed_smoothing
            self.speed_deg_per_frame = a * self.speed_deg_per_frame + (1 - a) * (
                new - self.angle_deg
            )
            self.angle_deg = new
            return self.angle_deg
        rel = self.relative_angle(taxels_kpa)
        if math.isnan(rel) or not math.isfinite(ee_angle_deg):
            return self.angle_deg
        raw = rel + ee_angle_deg
        prev = self.angle_deg
        self.angle_deg = prev + ((raw - prev + 90.0) % 180.0) - 90.0
        return self.angle_deg
