"""Barometric finger sensors (TakkTile-class), as on the hand of paper 001.

Each finger carries a row of small barometers cast in rubber: 5 on the proximal link and
4 on the distal link. A barometer reports ONE value, the pressure the rubber passes on to
it, which falls off with the distance between the contact and the sensor (the rubber
spreads a point load over a few millimetres). The model:

* ideal value of sensor i: ``counts_per_n * sum_c F_c * k(along_c - x_i) * k'(across_c)``
  with Gaussian kernels of widths ``spread_mm`` (along the row) and ``across_spread_mm``; a contact midway between two
  sensors reaches each of them weakly (the paper's slow reaction between sensors);
* per-sensor sensitivity (gain) spread, fixed per hand; read noise; integer output (the
  paper's resolution limit), clipped to the ADC range, baseline 0;
* faults: unreliable distal sensors (extra noise, random drop-outs and stuck readings)
  and broken fingers whose sensors report nothing (the paper's hand had both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.hand.interface import N_DISTAL, N_PROXIMAL, N_SENSORS

__all__ = [
    "BarometerConfig",
    "FaultConfig",
    "BarometerRow",
    "BarometerHand",
    "link_response",
    "links_response",
]


@dataclass(frozen=True)
class BarometerConfig:
    """One finger's row of barometers (geometry of the response, noise, resolution)."""

    pitch_mm: float = param(11.0, unit="mm", ge=3.0, le=30.0, doc="Sensor spacing along a link.")
    spread_mm: float = param(
        3.5,
        unit="mm",
        ge=0.5,
        le=20.0,
        doc="Std of the rubber's spatial response: a contact this far from a sensor "
        "reaches it at 61%, one at half the pitch (between two sensors) at 37% or less.",
    )
    across_spread_mm: float = param(
        8.0,
        unit="mm",
        ge=0.5,
        le=30.0,
        doc="Std of the response across the finger width (the rubber spans the width; "
        "the sensor sits on the centre line).",
    )
    counts_per_n: float = param(
        20.0, unit="counts/N", gt=0.0, le=1000.0, doc="Sensitivity for a load on the sensor."
    )
    gain_spread: float = param(
        0.15,
        ge=0.0,
        le=0.8,
        doc="Relative std of the sensitivity between sensors (the paper: 'variable and "
        "inconsistent'), fixed per hand.",
    )
    noise_counts: float = param(
        0.3, unit="counts", ge=0.0, le=20.0, doc="Gaussian read noise before rounding (std)."
    )
    full_scale_counts: int = param(1000, unit="counts", ge=10, le=65535, doc="ADC maximum.")
    time_constant_s: float = param(
        0.0,
        unit="s",
        ge=0.0,
        le=0.1,
        doc="First-order lag of the rubber and the barometer's filter (0 = none); it smooths "
        "MuJoCo's contact flicker and delays every detector (docs/hold_evaluation/NOTES.md).",
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class FaultConfig:
    """The paper's faulty hardware: unreliable distal sensors, a broken finger."""

    unreliable_distal: bool = param(
        True, doc="Distal sensors are unreliable (the paper did not use them)."
    )
    distal_noise_counts: float = param(
        4.0, unit="counts", ge=0.0, le=100.0, doc="Extra read noise of unreliable distal sensors."
    )
    distal_dropout: float = param(
        0.05, ge=0.0, le=1.0, doc="Chance per sample that an unreliable distal sensor reads 0."
    )
    distal_stuck_fraction: float = param(
        0.25, ge=0.0, le=1.0, doc="Share of unreliable distal sensors stuck at one value."
    )
    broken_fingers: tuple[int, ...] = param(
        (1,),
        ge=0,
        le=2,
        doc="Fingers (0, 1, 2) whose sensors read 0: the paper's hand had sensors on two "
        "fingers only; finger 1 (the second of the pair) is the broken one here.",
    )

    def __post_init__(self) -> None:
        validate(self)


def _erf(x: np.ndarray) -> np.ndarray:
    """Error function of a few values (the standard library's, elementwise)."""
    return np.array([math.erf(v) for v in np.asarray(x, float).ravel()]).reshape(np.shape(x))


def link_response(
    config: BarometerConfig,
    x_mm: np.ndarray,
    along_mm: np.ndarray,
    across_mm: np.ndarray,
    force_n: np.ndarray,
) -> np.ndarray:
    """Noise-free values (counts, float) of the sensors at ``x_mm`` along one link for
    contact points ``(along_mm, across_mm, force_n)`` on it (arrays of one length).

    A physics engine reports a flat face pressed on the rubber as a few points at the
    corners of the contact patch. When the points span more than ``2 * spread_mm`` along
    the link, their force is spread as a uniform line load between the outermost points
    carrying at least 20% of the largest point force (what the rubber carries); otherwise
    each point is a point load.
    """
    cfg = config
    c2 = 2.0 * cfg.across_spread_mm**2
    along, force = np.asarray(along_mm, float), np.asarray(force_n, float)
    w_across = force * np.exp(-np.square(across_mm) / c2)
    if along.size > 1:
        strong = along[force >= 0.2 * float(force.max())]  # ignore grazing points
        lo, hi = float(strong.min()), float(strong.max())
        if hi - lo > 2.0 * cfg.spread_mm:
            k = math.sqrt(2.0) * cfg.spread_mm
            bounds = _erf(np.stack([hi - x_mm, lo - x_mm]) / k)
            frac = 0.5 * (bounds[0] - bounds[1])  # share of the load
            line = frac * (math.sqrt(2.0 * math.pi) * cfg.spread_mm / (hi - lo))
            return line * float(w_across.sum()) * cfg.counts_per_n
    kernel = np.exp(-np.square(x_mm[:, None] - along[None, :]) / (2.0 * cfg.spread_mm**2))
    return (kernel @ w_across) * cfg.counts_per_n


#: link indices (the one-hot of contact points to links)
_LINK_INDEX = np.arange(64)


def links_response(
    config: BarometerConfig,
    sensor_x_mm: np.ndarray,
    codes: np.ndarray,
    along_mm: np.ndarray,
    across_mm: np.ndarray,
    force_n: np.ndarray,
) -> np.ndarray:
    """:func:`link_response` of many links at once: ``sensor_x_mm`` (links x sensors,
    missing sensors far away), contact points with the index of their link in ``codes``;
    returns links x sensors (vectorised over the links, the same rule per link)."""
    cfg = config
    if codes.size == 0:
        return np.zeros(sensor_x_mm.shape)
    w = force_n * np.exp(np.square(across_mm) * (-0.5 / cfg.across_spread_mm**2))
    kernel = np.exp(np.square(sensor_x_mm[codes] - along_mm[:, None]) * (-0.5 / cfg.spread_mm**2))
    onehot = np.equal.outer(_LINK_INDEX[: len(sensor_x_mm)], codes)
    out = onehot @ (kernel * w[:, None])
    if float(along_mm.max()) - float(along_mm.min()) > 2.0 * cfg.spread_mm:
        # a link's strong points (>= 20% of its largest) may span a line load
        peak = np.where(onehot, force_n, 0.0).max(axis=1)
        strong = onehot & (force_n >= 0.2 * peak[:, None])
        lo = np.where(strong, along_mm, np.inf).min(axis=1)
        hi = np.where(strong, along_mm, -np.inf).max(axis=1)
        line = np.flatnonzero(np.isfinite(lo) & (hi - lo > 2.0 * cfg.spread_mm))
        if line.size:
            k = math.sqrt(2.0) * cfg.spread_mm
            x = sensor_x_mm[line]
            ends = _erf(np.stack([hi[line, None] - x, lo[line, None] - x]) / k)
            span = (hi - lo)[line, None]
            total = (onehot[line] @ w)[:, None]
            out[line] = (
                0.5 * (ends[0] - ends[1]) * math.sqrt(2.0 * math.pi) * cfg.spread_mm / span * total
            )
    return out * cfg.counts_per_n


class BarometerRow:
    """The 9 barometers of one finger (5 proximal, 4 distal) with their fixed imperfections.

    Args:
        config: response, noise and resolution.
        faults: the fault model; ``broken`` marks this finger as broken.
        proximal_x_mm / distal_x_mm: sensor positions along each link from its joint.
        rng: draws this finger's gains and stuck sensors (fixed for the episode).
    """

    def __init__(
        self,
        config: BarometerConfig,
        faults: FaultConfig,
        proximal_x_mm: np.ndarray,
        distal_x_mm: np.ndarray,
        rng: np.random.Generator,
        broken: bool = False,
    ) -> None:
        if len(proximal_x_mm) != N_PROXIMAL or len(distal_x_mm) != N_DISTAL:
            raise ConfigError(f"a finger has {N_PROXIMAL} proximal and {N_DISTAL} distal sensors")
        self.config, self.faults, self.broken = config, faults, broken
        self.x_mm = (np.asarray(proximal_x_mm, float), np.asarray(distal_x_mm, float))
        n = N_SENSORS
        self.gains = np.clip(1.0 + config.gain_spread * rng.standard_normal(n), 0.2, None)
        self.stuck = np.full(n, -1)
        if faults.unreliable_distal:
            for i in range(N_PROXIMAL, n):
                if rng.random() < faults.distal_stuck_fraction:
                    self.stuck[i] = int(rng.integers(0, 8))
        self._hand = BarometerHand([self])

    def ideal(self, contacts: list[tuple[int, float, float, float]]) -> np.ndarray:
        """Noise-free values (counts, float) for ``(link, along_mm, across_mm, force_n)``
        contacts; link 0 = proximal, 1 = distal (see :func:`link_response`)."""
        out = np.zeros(N_SENSORS)
        for link, part in ((0, slice(0, N_PROXIMAL)), (1, slice(N_PROXIMAL, N_SENSORS))):
            pts = [(a, c, f) for (lk, a, c, f) in contacts if lk == link]
            if pts:
                arr = np.asarray(pts, dtype=float)
                out[part] = link_response(self.config, self.x_mm[link], *arr.T)
        return out

    def read(self, ideal: np.ndarray, rng: np.random.Generator, dt_s: float = 0.0) -> np.ndarray:
        """Integer readings (int64, shape (9,)) for ideal values; ``dt_s`` since the last
        reading drives the sensor's lag (0: no lag)."""
        return self._hand.read(np.asarray(ideal, float)[None, :], rng, dt_s)[0]


class DrawBlocks:
    """Random draws of one shape taken from ``rng`` a block at a time (one generator call
    per ``block`` readings instead of one per reading); ``make(rng, n)`` draws ``n`` of
    them (default: standard normals of ``shape``)."""

    def __init__(
        self, rng: np.random.Generator, shape: tuple[int, ...], make=None, block: int = 256
    ):
        self.rng, self._block = rng, int(block)
        self._make = make or (lambda r, n: r.standard_normal((n, *shape)))
        self._buf: np.ndarray | None = None
        self._i = 0

    def next(self) -> np.ndarray:
        if self._buf is None or self._i >= len(self._buf):
            self._buf = self._make(self.rng, self._block)
            self._i = 0
        self._i += 1
        return self._buf[self._i - 1]


class BarometerHand:
    """The rows of every finger read together.

    The per-finger imperfections are those of the :class:`BarometerRow` objects given;
    :meth:`read` turns ideal values (fingers x 9) into the integer readings. The read noise
    and the unreliable distal sensors' drop-outs of many readings are drawn at once.
    """

    def __init__(self, rows: list[BarometerRow]) -> None:
        if not rows:
            raise ConfigError("a hand needs at least one row of barometers")
        self.rows = rows
        self.config, self.faults = rows[0].config, rows[0].faults
        self.gains = np.stack([r.gains for r in rows])
        self.stuck = np.stack([r.stuck for r in rows])
        self.broken = np.array([r.broken for r in rows])
        # readings that do not follow the load: stuck sensors, broken fingers (0)
        self._fixed = (self.stuck >= 0) | self.broken[:, None]
        self._fixed_value = np.where(self.broken[:, None], 0, np.maximum(self.stuck, 0))
        self._state: np.ndarray | None = None
        self._draws: DrawBlocks | None = None

    def _draw(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` readings' (additive noise in counts, 1 where a sensor is not dropped
        out): shape (count, 2, fingers, 9)."""
        cfg, f = self.config, self.faults
        n = len(self.rows)
        out = np.empty((count, 2, n, N_SENSORS))
        out[:, 0] = rng.standard_normal((count, n, N_SENSORS)) * cfg.noise_counts
        out[:, 1] = 1.0
        if f.unreliable_distal:
            out[:, 0, :, N_PROXIMAL:] += f.distal_noise_counts * rng.standard_normal(
                (count, n, N_DISTAL)
            )
            out[:, 1, :, N_PROXIMAL:] = rng.random((count, n, N_DISTAL)) >= f.distal_dropout
        return out

    def read(self, ideal: np.ndarray, rng: np.random.Generator, dt_s: float = 0.0) -> np.ndarray:
        """Integer readings (int64, fingers x 9) for ideal values (fingers x 9)."""
        cfg = self.config
        if cfg.time_constant_s > 0.0 and dt_s > 0.0:
            if self._state is None:
                self._state = np.array(ideal, float)
            else:
                self._state += dt_s / (cfg.time_constant_s + dt_s) * (ideal - self._state)
            ideal = self._state
        if self._draws is None or self._draws.rng is not rng:
            self._draws = DrawBlocks(rng, (), make=self._draw)
        noise, keep = self._draws.next()
        value = (ideal * self.gains + noise) * keep
        np.rint(value, out=value)
        np.clip(value, 0, cfg.full_scale_counts, out=value)
        return np.where(self._fixed, self._fixed_value, value).astype(np.int64)
