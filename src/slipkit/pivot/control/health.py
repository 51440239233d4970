"""Which taxels can be trusted, frame by frame, and the image rebuilt without the others.

Both pads press on the same object from opposite sides and are expressed in the same tool
frame, so they see the same footprint: a taxel that cannot be trusted is replaced by the
same taxel of the other pad (scaled by the ratio of the two pads' loads), and a dead pad by
the other pad. The controllers and the touch estimate then keep working on one pad, and
the model's 56 inputs stay in the range it was trained on.

A taxel is invalid when it reads NaN, inf, a negative value or more than the sensor's full
scale, or full scale while the same taxel of the other (live) pad reads less than half of it
(now);
when it has kept exactly the same value (above 0, below full scale) over ``stuck_frames``
frames in which the same taxel of the other pad, or most loaded taxels of its own pad,
changed (stuck); or when it has read exactly 0 for ``dead_frames`` while the same taxel of
the other pad read more than ``dead_kpa`` (dead; a live taxel at the noise floor reads
above 0 now and then). A reading at full scale on both pads is kept (a hard squeeze
saturates both). A pad is dead when it has read no load for ``dead_pad_frames`` while the
other pad carried more than ``dead_pad_kpa``.
Pure numpy, no MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import param, validate

__all__ = ["TaxelHealthConfig", "TaxelHealth"]


@dataclass(frozen=True)
class TaxelHealthConfig:
    """When a taxel or a pad counts as invalid."""

    full_scale_kpa: float = param(
        400.0,
        unit="kPa",
        gt=1.0,
        le=10000.0,
        doc="The array's full scale: readings above it are invalid; at it, saturated: kept "
        "when the other pad's taxel reads at least half of it (a hard squeeze), else invalid.",
    )
    stuck_frames: int = param(
        20, ge=2, le=10000, doc="Frames of an unchanged non-zero value (others changing) = stuck."
    )
    dead_frames: int = param(
        30,
        ge=1,
        le=10000,
        doc="Frames of exactly 0 while the other pad's taxel is loaded = dead (a live taxel "
        "at the noise floor reads above 0 now and then).",
    )
    dead_pad_frames: int = param(
        3, ge=1, le=10000, doc="Frames of no load at all while the other pad is loaded = dead pad."
    )
    dead_kpa: float = param(
        15.0,
        unit="kPa",
        gt=0.0,
        le=1000.0,
        doc="Load of the other pad's taxel that a live taxel shows.",
    )
    dead_pad_kpa: float = param(
        30.0,
        unit="kPa",
        gt=0.0,
        le=10000.0,
        doc="Total load of the other pad that a live pad shows.",
    )

    def __post_init__(self) -> None:
        validate(self)


class TaxelHealth:
    """Tracks the validity of every taxel of a (pads, rows, cols) array over frames."""

    def __init__(self, config: TaxelHealthConfig | None = None) -> None:
        self.config = config or TaxelHealthConfig()
        self.reset()

    def reset(self) -> None:
        self._prev: np.ndarray | None = None
        self._same = None  # frames each taxel kept its value
        self._zero_loaded = None  # frames each taxel read 0 while its mirror was loaded
        self._pad_silent = None  # frames each pad read nothing while the other was loaded
        self.known_bad: np.ndarray | None = None  # stuck or dead (latched for the trial)
        self.valid: np.ndarray | None = None
        self.dead_pads: tuple[int, ...] = ()

    def update(self, taxels_kpa) -> np.ndarray:
        """Take one frame; returns the validity mask (pads, rows, cols) of this frame."""
        x = np.asarray(taxels_kpa, dtype=float)
        c = self.config
        if self._prev is None or self._prev.shape != x.shape:
            self._same = np.zeros(x.shape, dtype=int)
            self._zero_loaded = np.zeros(x.shape, dtype=int)
            self._pad_silent = np.zeros(x.shape[0], dtype=int)
            self.known_bad = np.zeros(x.shape, dtype=bool)
            self._prev = np.full(x.shape, np.nan)
        now_bad = ~np.isfinite(x) | (x < 0.0) | (x > c.full_scale_kpa)
        if x.shape[0] == 2:  # saturated while the other (live) pad's taxel reads less than
            # half of that: a fault (a hard squeeze saturates both pads)
            full = x >= c.full_scale_kpa
            other = np.where(now_bad, 0.0, x)[::-1]
            live = other.reshape(2, -1).sum(axis=1) > c.dead_pad_kpa
            now_bad |= full & (other < 0.5 * c.full_scale_kpa) & live.reshape(2, 1, 1)
        clean = np.where(now_bad, 0.0, x)
        # a reading at full scale is a saturated, not a stuck, taxel: it still says "hard"
        same = (x == self._prev) & (x > 0.0) & (x < c.full_scale_kpa) & ~now_bad
        changed = (x != self._prev) & np.isfinite(x) & np.isfinite(self._prev)
        # evidence of a stuck taxel: it kept its value while the same taxel of the other
        # pad changed, or while most loaded taxels of its pad changed (a steady footprint
        # keeps them all; read noise moves every live one)
        loaded = (x > 0.0) & ~now_bad
        flat_c = changed.reshape(x.shape[0], -1)
        flat_l = loaded.reshape(x.shape[0], -1)
        share = (flat_c & flat_l).sum(axis=1) / np.maximum(flat_l.sum(axis=1), 1)
        witness = np.broadcast_to((share > 0.5).reshape((-1,) + (1,) * (x.ndim - 1)), x.shape)
        if x.shape[0] == 2:
            witness = witness | changed[::-1]
        self._same = np.where(same, self._same + witness, 0)
        self._prev = x.copy()
        stuck = self._same >= c.stuck_frames
        if x.shape[0] == 2:
            mirror = clean[::-1]
            loaded = (clean <= 0.0) & (mirror > c.dead_kpa) & ~now_bad[::-1]
            self._zero_loaded = np.where(
                loaded, self._zero_loaded + 1, self._zero_loaded * (clean <= 0.0)
            )
            totals = clean.reshape(2, -1).sum(axis=1)
            silent = (totals <= 0.0) & (totals[::-1] > c.dead_pad_kpa)
            self._pad_silent = np.where(
                silent, self._pad_silent + 1, self._pad_silent * (totals <= 0.0)
            )
            self.dead_pads = tuple(
                int(p) for p in np.flatnonzero(self._pad_silent >= c.dead_pad_frames)
            )
        # a taxel flagged dead that reads a load again, or flagged stuck that changes, is alive
        self.known_bad &= (clean <= 0.0) | (self._same > 0)
        self.known_bad |= stuck | (self._zero_loaded >= c.dead_frames)
        valid = ~now_bad & ~self.known_bad
        for p in self.dead_pads:
            valid[p] = False
        self.valid = valid
        return valid

    def repaired(self, taxels_kpa) -> np.ndarray:
        """The frame with every invalid taxel replaced from the other pad (or 0)."""
        x = np.asarray(taxels_kpa, dtype=float)
        valid = self.update(x)
        out = np.where(valid, x, 0.0)
        if x.shape[0] != 2:
            return out
        both = valid[0] & valid[1]
        loads = [float(out[p][both].sum()) for p in (0, 1)]
        for p in (0, 1):
            q = 1 - p
            ratio = loads[p] / loads[q] if loads[q] > 0.0 and loads[p] > 0.0 else 1.0
            fill = ~valid[p] & valid[q]
            out[p][fill] = out[q][fill] * ratio
        return out

    @property
    def any_valid(self) -> bool:
        """Whether the last frame had at least one valid taxel."""
        return self.valid is not None and bool(self.valid.any())
