"""Which barometer readings can be trusted, and the readings with the others held.

A reading is invalid when it is NaN, inf, negative or at the sensor's full scale
(saturated: it carries no information about a change). An invalid reading is replaced by
the sensor's last valid one (0 before any), so the slip detectors, which watch changes,
see no change there and keep working on the other sensors and the other finger; a dead
finger (every sensor 0) looks like an unloaded one, and they rely on the other. The same
sample-and-hold cleans non-finite motor loads. Pure numpy, no MuJoCo.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PressureHealth"]


class PressureHealth:
    """Per-sensor sample-and-hold of the last valid reading.

    Args:
        full_scale_counts: the ADC maximum; readings at it count as saturated (invalid).
    """

    def __init__(self, full_scale_counts: float = 1000.0) -> None:
        self.full_scale_counts = float(full_scale_counts)
        self.reset()

    def reset(self) -> None:
        self._pressure: np.ndarray | None = None
        self._load: np.ndarray | None = None
        self.valid: np.ndarray | None = None

    def pressure(self, pressure) -> np.ndarray:
        """The readings (float) with every invalid one replaced by its last valid value."""
        p = np.asarray(pressure, dtype=float)
        valid = np.isfinite(p) & (p >= 0.0) & (p < self.full_scale_counts)
        if self._pressure is None or self._pressure.shape != p.shape:
            self._pressure = np.zeros(p.shape)
        self._pressure = np.where(valid, p, self._pressure)
        self.valid = valid
        return self._pressure.copy()

    def load(self, motor_load_n) -> np.ndarray | None:
        """Motor loads with non-finite values replaced by the last finite ones."""
        if motor_load_n is None:
            return None
        x = np.asarray(motor_load_n, dtype=float)
        if self._load is None or self._load.shape != x.shape:
            self._load = np.zeros(x.shape)
        self._load = np.where(np.isfinite(x), x, self._load)
        return self._load.copy()
