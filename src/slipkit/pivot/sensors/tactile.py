"""Tactile sensor models: a static taxel array and a dynamic (vibration) sensor.

These are pure numpy models, used by the pivot world and usable behind hardware. A world supplies the raw physical
quantities (penetration depth at fine sample points on the pad, the pad's normal force,
sliding speed under the contact) and the models turn them into what a real sensor
reports, with its imperfections (per-taxel gain spread, dead taxels, noise, quantisation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.pivot.interface import TAXEL_COLS, TAXEL_ROWS

__all__ = [
    "TaxelArrayConfig",
    "TaxelArray",
    "TaxelArrays",
    "DynamicSensorConfig",
    "DynamicSensor",
]


@dataclass(frozen=True)
class TaxelArrayConfig:
    """A static pressure array on one finger pad (the paper's 4x7 matrix per finger).

    Rows run along the finger (from the palm to the tip), columns across it (from the
    gripper's top edge down). Values are pressures in kPa: the normal force carried by a
    taxel divided by its area.
    """

    rows: int = param(TAXEL_ROWS, ge=1, le=64, doc="Taxels along the finger.")
    cols: int = param(TAXEL_COLS, ge=1, le=64, doc="Taxels across the finger.")
    pitch_mm: float = param(5.0, unit="mm", gt=0.5, le=20.0, doc="Taxel spacing (square taxels).")
    oversample: int = param(
        4, ge=1, le=8, doc="Physics samples per taxel per axis; averaged into one taxel."
    )
    noise_kpa: float = param(0.3, unit="kPa", ge=0.0, le=100.0, doc="Gaussian read noise (std).")
    gain_spread: float = param(
        0.05, ge=0.0, le=0.5, doc="Relative std of the per-taxel sensitivity (fixed per sensor)."
    )
    dead_taxel_fraction: float = param(
        0.0, ge=0.0, le=0.5, doc="Share of taxels that always read 0 (chosen per sensor)."
    )
    quantization_kpa: float = param(
        0.1, unit="kPa", ge=0.0, le=50.0, doc="Output step (ADC resolution); 0 = continuous."
    )
    full_scale_kpa: float = param(400.0, unit="kPa", gt=1.0, le=10000.0, doc="Saturation pressure.")

    def __post_init__(self) -> None:
        validate(self)

    @property
    def taxel_area_m2(self) -> float:
        return (self.pitch_mm * 1e-3) ** 2

    @property
    def size_mm(self) -> tuple[float, float]:
        """Pad size (along the finger, across it) covered by taxels."""
        return self.rows * self.pitch_mm, self.cols * self.pitch_mm


class TaxelArray:
    """One pad's static array: bins fine depth samples into taxels and adds sensor effects.

    Args:
        config: the array's geometry and imperfections.
        along_mm: position of every fine sample along the finger, pad centre = 0.
        across_mm: position of every fine sample across the finger (up = positive).
        rng: draws this sensor's fixed gains and dead taxels.
    """

    def __init__(
        self,
        config: TaxelArrayConfig,
        along_mm: np.ndarray,
        across_mm: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        self.config = config
        length, height = config.size_mm
        rows = np.floor((np.asarray(along_mm) + length / 2) / config.pitch_mm).astype(int)
        cols = np.floor((height / 2 - np.asarray(across_mm)) / config.pitch_mm).astype(int)
        if (
            rows.min() < 0
            or rows.max() >= config.rows
            or cols.min() < 0
            or cols.max() >= config.cols
        ):
            raise ConfigError("tactile samples fall outside the taxel grid: pad and array disagree")
        self._flat_index = rows * config.cols + cols
        n = config.rows * config.cols
        counts = np.bincount(self._flat_index, minlength=n)
        if counts.min() == 0:
            raise ConfigError("a taxel has no physics sample: raise tactile.oversample")
        self._inv_counts = 1.0 / counts
        self.gains = np.clip(1.0 + config.gain_spread * rng.standard_normal(n), 0.0, None)
        n_dead = int(round(config.dead_taxel_fraction * n))
        self.gains[rng.choice(n, size=n_dead, replace=False)] = 0.0

    def ideal_image(self, depth: np.ndarray, normal_force_n: float) -> np.ndarray:
        """Noise-free pressures (kPa), shape (rows, cols).

        The contact footprint and its shape come from the penetration depth of the fine
        samples; the total is scaled so that the pressures integrate to the pad's normal
        force, which is what a calibrated pressure array reports.
        """
        cfg = self.config
        per_taxel = np.bincount(self._flat_index, weights=depth, minlength=cfg.rows * cfg.cols)
        per_taxel *= self._inv_counts
        total = per_taxel.sum()
        if total <= 0.0 or normal_force_n <= 0.0:
            return np.zeros((cfg.rows, cfg.cols))
        pressure_kpa = per_taxel * (normal_force_n / total) / cfg.taxel_area_m2 * 1e-3
        return pressure_kpa.reshape(cfg.rows, cfg.cols)

    def read(self, ideal_kpa: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """What the sensor reports for an ideal pressure image: gains, noise, clip, quantise."""
        cfg = self.config
        out = ideal_kpa.ravel() * self.gains
        if cfg.noise_kpa > 0.0:
            out = out + cfg.noise_kpa * rng.standard_normal(out.shape)
        out = np.clip(out, 0.0, cfg.full_scale_kpa)
        if cfg.quantization_kpa > 0.0:
            out = np.round(out / cfg.quantization_kpa) * cfg.quantization_kpa
        out[self.gains == 0.0] = 0.0
        return out.reshape(cfg.rows, cfg.cols)


class TaxelArrays:
    """Several pads' :class:`TaxelArray` of one configuration, read in one vectorised pass.

    The numbers are those of reading each array in turn (:meth:`TaxelArray.ideal_image`,
    then :meth:`TaxelArray.read` with its share of the noise draws): the same operations
    run element-wise over all pads at once, which a world that reads every pad on every
    frame needs (one numpy call costs about as much for 2 x 28 taxels as for 28).

    Args:
        arrays: the pads' arrays; all share one :class:`TaxelArrayConfig` and sample count.
    """

    def __init__(self, arrays: list[TaxelArray]) -> None:
        cfg = arrays[0].config
        if any(a.config != cfg for a in arrays):
            raise ConfigError("TaxelArrays: every pad's array must share one TaxelArrayConfig")
        self.config = cfg
        self.arrays = list(arrays)
        per_pad = cfg.rows * cfg.cols
        self._n_taxels = len(arrays) * per_pad
        self._flat_index = np.concatenate(
            [a._flat_index + i * per_pad for i, a in enumerate(arrays)]
        )
        self._inv_counts = np.concatenate([a._inv_counts for a in arrays])
        self.gains = np.concatenate([a.gains for a in arrays])
        self._dead = self.gains == 0.0

    def ideal_images(self, depth: np.ndarray, normal_force_n: list[float]) -> np.ndarray:
        """Noise-free pressures (kPa) of every pad, shape (pads, rows * cols).

        ``depth``: (pads, samples) penetration depths; ``normal_force_n``: one per pad.
        """
        per_taxel = np.bincount(self._flat_index, weights=depth.ravel(), minlength=self._n_taxels)
        per_taxel *= self._inv_counts
        per_taxel = per_taxel.reshape(len(self.arrays), -1)
        scale = []
        for total, force in zip(per_taxel.sum(axis=1).tolist(), normal_force_n, strict=True):
            scale.append(force / total if total > 0.0 and force > 0.0 else 0.0)
        area = self.config.taxel_area_m2
        return per_taxel * np.array(scale)[:, None] / area * 1e-3

    def read(self, ideal_kpa: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
        """What the sensors report, shape (pads, rows, cols); ``noise``: standard normal
        draws, one per taxel (pad by pad), or None when ``noise_kpa`` is 0."""
        cfg = self.config
        out = ideal_kpa.ravel() * self.gains
        if cfg.noise_kpa > 0.0:
            out += cfg.noise_kpa * noise
        np.maximum(out, 0.0, out=out)
        np.minimum(out, cfg.full_scale_kpa, out=out)
        if cfg.quantization_kpa > 0.0:
            out /= cfg.quantization_kpa
            np.rint(out, out=out)
            out *= cfg.quantization_kpa
        out[self._dead] = 0.0
        return out.reshape(len(self.arrays), cfg.rows, cfg.cols)


@dataclass(frozen=True)
class DynamicSensorConfig:
    """The dynamic (vibration) channel of one finger, in arbitrary units (a.u.).

    A piezo-type element responds to sliding under load and to changes of the normal
    force, not to a steady pressure. The model: ``slip_gain`` a.u. per mm/s of
    load-weighted sliding speed plus ``force_rate_gain`` a.u. per N/s of normal-force
    change, low-passed with ``time_constant_s``, plus read noise.
    """

    slip_gain: float = param(1.0, unit="a.u./(mm/s)", ge=0.0, le=100.0, doc="Response to sliding.")
    force_rate_gain: float = param(
        0.05, unit="a.u./(N/s)", ge=0.0, le=10.0, doc="Response to normal-force change."
    )
    time_constant_s: float = param(
        0.01, unit="s", ge=0.0, le=0.5, doc="First-order smoothing of the rectified signal."
    )
    noise: float = param(0.05, unit="a.u.", ge=0.0, le=10.0, doc="Gaussian read noise (std).")
    full_scale: float = param(500.0, unit="a.u.", gt=0.0, le=1e5, doc="Saturation.")

    def __post_init__(self) -> None:
        validate(self)


class DynamicSensor:
    """Stateful dynamic channel of one finger; call :meth:`update` once per sensor frame."""

    def __init__(self, config: DynamicSensorConfig) -> None:
        self.config = config
        self._state = 0.0

    def reset(self) -> None:
        self._state = 0.0

    def update(
        self,
        slip_speed_mm_s: float,
        force_rate_n_s: float,
        dt_s: float,
        rng: np.random.Generator,
    ) -> float:
        draw = rng.standard_normal() if self.config.noise > 0.0 else 0.0
        return self.update_with_draw(slip_speed_mm_s, force_rate_n_s, dt_s, draw)

    def update_with_draw(
        self, slip_speed_mm_s: float, force_rate_n_s: float, dt_s: float, draw: float
    ) -> float:
        """:meth:`update` with its standard normal noise draw given (a world that draws
        all of a frame's noise in one block)."""
        cfg = self.config
        drive = cfg.slip_gain * abs(slip_speed_mm_s) + cfg.force_rate_gain * abs(force_rate_n_s)
        if cfg.time_constant_s > 0.0:
            alpha = dt_s / (cfg.time_constant_s + dt_s)
            self._state += alpha * (drive - self._state)
        else:
            self._state = drive
        value = self._state
        if cfg.noise > 0.0:
            value = abs(value + cfg.noise * draw)
        return float(min(value, cfg.full_scale))
