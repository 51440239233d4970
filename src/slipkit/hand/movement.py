"""Recorded arm movements for the hand world: timed waypoints of the hand's pose.

A movement file holds rows ``t_s, x_mm, y_mm, z_mm, roll_deg``. ``roll_deg`` turns the hand
about its grasp axis: 0 = fingers point down (gravity pulls the object along the fingers,
across the sensor rows' positions); 90 = fingers horizontal, finger width vertical (gravity
pulls the object across the finger width, along no sensor row: the paper's orientation
dependence). MuJoCo-free: a hardware backend replays the same files.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from slipkit.core.config import MAX_FILE_BYTES, ConfigError, load_mapping, short_repr
from slipkit.core.runs import write_text

__all__ = [
    "Movement",
    "load_movement",
    "lift_hold_carry",
    "lift_hold",
    "lift_shake",
    "MOTIONS",
    "make_motion",
]


class Movement:
    """A recorded arm movement: timed waypoints of the hand's position and roll.

    Columns: ``t_s`` (from the start of the replay, increasing), ``x_mm, y_mm, z_mm`` (hand
    position offset from the start pose, world frame), ``roll_deg`` (hand orientation about
    its grasp axis, see the module docstring). Between waypoints the hand moves on a smooth
    (cosine) blend with zero velocity at every waypoint, so replays are identical and
    accelerations bounded. After the last waypoint it stays there.
    """

    COLUMNS = ("t_s", "x_mm", "y_mm", "z_mm", "roll_deg")

    def __init__(self, waypoints: np.ndarray, name: str = "movement") -> None:
        w = np.asarray(waypoints, dtype=float)
        if w.ndim != 2 or w.shape[1] != 5 or len(w) < 1:
            raise ConfigError(f"movement {name!r}: need rows of {', '.join(self.COLUMNS)}")
        if not np.all(np.isfinite(w)):
            raise ConfigError(f"movement {name!r}: values must be finite")
        if w[0, 0] != 0.0 or np.any(np.diff(w[:, 0]) <= 0.0):
            raise ConfigError(f"movement {name!r}: t_s must start at 0 and increase")
        if np.any(np.abs(w[:, 1:4]) > 1000.0):
            raise ConfigError(f"movement {name!r}: positions must lie in [-1000, 1000] mm")
        if np.any(np.abs(w[:, 4]) > 180.0):
            raise ConfigError(f"movement {name!r}: roll_deg must lie in [-180, 180] deg")
        self.waypoints, self.name = w, name

    @property
    def duration_s(self) -> float:
        return float(self.waypoints[-1, 0])

    def pose(self, t: float) -> tuple[np.ndarray, float, np.ndarray, float]:
        """(position m, roll rad, velocity m/s, roll rate rad/s) at time ``t``."""
        w = self.waypoints
        if t <= 0.0 or len(w) == 1:
            p = w[0]
            return p[1:4] * 1e-3, math.radians(p[4]), np.zeros(3), 0.0
        if t >= w[-1, 0]:
            p = w[-1]
            return p[1:4] * 1e-3, math.radians(p[4]), np.zeros(3), 0.0
        i = int(np.searchsorted(w[:, 0], t, side="right")) - 1
        a, b = w[i], w[i + 1]
        span = b[0] - a[0]
        u = (t - a[0]) / span
        s = 0.5 - 0.5 * math.cos(math.pi * u)
        ds = 0.5 * math.pi * math.sin(math.pi * u) / span
        d = b[1:] - a[1:]
        p = a[1:] + s * d
        v = ds * d
        return p[:3] * 1e-3, math.radians(p[3]), v[:3] * 1e-3, math.radians(v[3])

    def poses(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`pose` at many times at once: position (n, 3) m, roll (n,) rad, velocity
        (n, 3) m/s, roll rate (n,) rad/s."""
        w = self.waypoints
        t = np.asarray(times, dtype=float)
        i = np.clip(np.searchsorted(w[:, 0], t, side="right") - 1, 0, max(len(w) - 2, 0))
        if len(w) == 1:
            p = np.repeat(w[:1, 1:], len(t), axis=0)
            v = np.zeros_like(p)
        else:
            a, b = w[i], w[i + 1]
            span = b[:, 0] - a[:, 0]
            u = np.clip((t - a[:, 0]) / span, 0.0, 1.0)
            s = 0.5 - 0.5 * np.cos(np.pi * u)
            ds = np.where((u > 0.0) & (u < 1.0), 0.5 * np.pi * np.sin(np.pi * u) / span, 0.0)
            d = b[:, 1:] - a[:, 1:]
            p = a[:, 1:] + s[:, None] * d
            v = ds[:, None] * d
        return p[:, :3] * 1e-3, np.radians(p[:, 3]), v[:, :3] * 1e-3, np.radians(v[:, 3])

    def with_roll(self, roll_deg: float) -> Movement:
        """The same movement at another (constant) hand orientation."""
        w = self.waypoints.copy()
        w[:, 4] = roll_deg
        return Movement(w, f"{self.name}@roll{roll_deg:g}")

    def to_csv(self, path: str | Path) -> Path:
        buf = io.StringIO(newline="")
        out = csv.writer(buf)
        out.writerow(self.COLUMNS)
        for row in self.waypoints:
            out.writerow([f"{v:g}" for v in row])
        return write_text(path, buf.getvalue())  # atomic


def load_movement(path: str | Path) -> Movement:
    """Read a movement file: CSV with the header ``t_s,x_mm,y_mm,z_mm,roll_deg``, or JSON
    ``{"waypoints": [[t_s, x_mm, y_mm, z_mm, roll_deg], ...]}``."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"movement file {short_repr(str(p), 120)} does not exist")
    if p.stat().st_size > MAX_FILE_BYTES:
        raise ConfigError(f"movement file {p.name!r} is larger than {MAX_FILE_BYTES // 2**20} MB")
    try:
        if p.suffix.lower() == ".json":
            data = load_mapping(p)
            rows = data["waypoints"]
        elif p.suffix.lower() == ".csv":
            with p.open(newline="", encoding="utf-8") as fh:
                reader = csv.reader(fh)
                header = [h.strip() for h in next(reader)]
                if tuple(header) != Movement.COLUMNS:
                    raise ConfigError(
                        f"movement file {p.name!r}: header must be {','.join(Movement.COLUMNS)}"
                    )
                rows = [[float(v) for v in row] for row in reader if row]
        else:
            raise ConfigError(f"movement file {p.name!r}: use .csv or .json")
    except ConfigError:
        raise
    except Exception as err:
        detail = short_repr(" ".join(str(err).split()), 200)
        raise ConfigError(f"movement file {p.name!r} could not be parsed: {detail}") from None
    try:
        waypoints = np.asarray(rows, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ConfigError(
            f"movement file {p.name!r}: waypoints must be rows of 5 numbers"
        ) from None
    return Movement(waypoints, p.stem)


def lift_hold_carry(roll_deg: float = 0.0) -> Movement:
    """The evaluation's movement: hold 0.3 s, lift 80 mm in 0.6 s, hold, carry 100 mm
    sideways in 0.8 s, hold until 4.2 s."""
    w = [
        (0.0, 0, 0, 0),
        (0.3, 0, 0, 0),
        (0.9, 0, 0, 80),
        (1.9, 0, 0, 80),
        (2.7, 0, 100, 80),
        (4.2, 0, 100, 80),
    ]
    return Movement(
        np.array([(*r, roll_deg) for r in w], dtype=float), f"lift_hold_carry@{roll_deg:g}"
    )


def lift_hold(roll_deg: float = 0.0) -> Movement:
    """Lift only: hold 0.3 s, lift 80 mm in 0.6 s, hold until 4.2 s (the arm still after
    0.9 s: a pull is met by the grip alone)."""
    w = [(0.0, 0, 0, 0), (0.3, 0, 0, 0), (0.9, 0, 0, 80), (4.2, 0, 0, 80)]
    return Movement(np.array([(*r, roll_deg) for r in w], dtype=float), f"lift_hold@{roll_deg:g}")


def lift_shake(
    roll_deg: float = 0.0,
    amplitude_mm: float = 15.0,
    frequency_hz: float = 3.0,
    axis: int = 1,
) -> Movement:
    """Lift as :func:`lift_hold`, then shake: from 1.2 s, 1.0 s of back-and-forth along
    world ``axis`` (0 x, 1 y, 2 z) by +-``amplitude_mm`` at ``frequency_hz`` (cosine blends
    between the turning points: peak speed pi x amplitude x 2 f), hold until 4.2 s."""
    if not (0.0 < amplitude_mm <= 100.0 and 0.2 <= frequency_hz <= 10.0 and axis in (0, 1, 2)):
        raise ConfigError(
            f"shake: amplitude_mm = {amplitude_mm:g} must lie in (0, 100], frequency_hz = "
            f"{frequency_hz:g} in [0.2, 10], axis in 0, 1, 2"
        )
    rows = [[0.0, 0, 0, 0], [0.3, 0, 0, 0], [0.9, 0, 0, 80], [1.2, 0, 0, 80]]
    half = 0.5 / frequency_hz
    n = max(2, int(round(1.0 / half)))
    for i in range(n):
        p = [0.0, 0.0, 80.0]
        p[axis] += amplitude_mm * (1 if i % 2 == 0 else -1)
        rows.append([1.2 + (i + 0.5) * half, *p])
    end = 1.2 + (n + 0.5) * half
    rows.append([end, 0, 0, 80])
    rows.append([max(4.2, end + 0.5), 0, 0, 80])
    return Movement(
        np.array([(*r, roll_deg) for r in rows], dtype=float), f"lift_shake@{roll_deg:g}"
    )


#: The arm motions of the evaluations, by name: each takes the hand's roll (deg).
MOTIONS = {"carry": lift_hold_carry, "lift": lift_hold, "shake": lift_shake}


def make_motion(name: str, roll_deg: float, **kwargs) -> Movement:
    """The arm motion ``name`` (one of :data:`MOTIONS`) at hand roll ``roll_deg``."""
    if name not in MOTIONS:
        raise ConfigError(f"motion {name!r} is not known; allowed: {', '.join(MOTIONS)}")
    return MOTIONS[name](roll_deg, **kwargs)
