"""Touch detection of paper 001: close until a sensor exceeds 1.0.

"This is done by monitoring if the pressure values on any of the sensors exceed a
threshold of 1.0 (unitless) while the hand is closing on the object." Each grasping
finger closes at a fixed motor speed and stops as soon as one of its own (proximal, the
paper's working) sensors exceeds the threshold, so both fingers end at first contact.
Pure numpy: runs against any world or hardware that reports pressures and motor positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate

__all__ = ["TouchConfig", "TouchCloser", "N_PROXIMAL_SENSORS"]

N_PROXIMAL_SENSORS = 5


@dataclass(frozen=True)
class TouchConfig:
    """Closing until touch."""

    threshold: float = param(
        1.0, unit="counts", ge=0.0, le=1000.0, doc="Touch = a sensor value above this (paper: 1.0)."
    )
    close_speed_rad_s: float = param(
        5.0, unit="rad/s", gt=0.0, le=50.0, doc="Motor closing speed while searching for touch."
    )
    fingers: tuple[int, ...] = param(
        (0, 2), ge=0, le=2, doc="The grasping fingers (the paper's two opposing fingers)."
    )
    use_distal: bool = param(False, doc="Also watch the distal sensors (the paper did not).")
    max_motor_rad: float = param(
        4.0, unit="rad", gt=0.0, le=10.0, doc="Give up (no object) at this motor position."
    )
    contact_preload_rad: float = param(
        0.03,
        unit="rad",
        ge=0.0,
        le=1.0,
        doc="Motor travel added at touch so the finger keeps resting on the object.",
    )

    def __post_init__(self) -> None:
        validate(self)
        if not self.fingers:
            raise ConfigError("touch.fingers must name at least one finger")


class TouchCloser:
    """Per-finger closing until touch; :meth:`update` returns the motor targets."""

    def __init__(self, config: TouchConfig | None = None, n_fingers: int = 3) -> None:
        self.config = config or TouchConfig()
        self.n_fingers = n_fingers
        self.reset()

    def reset(self) -> None:
        self.targets = np.zeros(self.n_fingers)
        self.touched = {k: False for k in self.config.fingers}
        self.failed = False

    @property
    def done(self) -> bool:
        return all(self.touched.values()) or self.failed

    def update(self, pressure: np.ndarray, dt_s: float) -> np.ndarray:
        """One control period: advance untouched fingers, stop touched ones."""
        cfg = self.config
        sensors = slice(None) if cfg.use_distal else slice(0, N_PROXIMAL_SENSORS)
        for k in cfg.fingers:
            if self.touched[k]:
                continue
            if float(np.max(pressure[k, sensors])) > cfg.threshold:
                self.touched[k] = True
                self.targets[k] += cfg.contact_preload_rad
            else:
                self.targets[k] = min(
                    cfg.max_motor_rad, self.targets[k] + cfg.close_speed_rad_s * dt_s
                )
                if self.targets[k] >= cfg.max_motor_rad:
                    self.failed = True
        return self.targets.copy()
