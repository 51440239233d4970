"""Tactile sources: static taxel arrays and dynamic channels from a sensor, a stream or a file.

:class:`TactileSource` is what the hardware backend reads once per control period: the
newest :class:`TactileReading` (taxels in kPa, shape (pads, rows, cols), the dynamic
channels, the sensor's time stamp and frame number), or None when nothing new arrived.

**The serial frame format** of the reference implementation (:class:`SerialTactileSource`),
little-endian, one frame per sensor sample::

    offset  size       field
    0       2          magic 0xA5 0x5A
    2       1          format version (1)
    3       1          pads P (2)
    4       1          rows R (7)
    5       1          columns C (4)
    6       1          dynamic channels D (2)
    7       4          frame number, uint32 (consecutive; a gap = dropped frames)
    11      8          time stamp, uint64, microseconds on the sensor's clock
    19      2 P R C    static taxels, uint16 raw counts, pad-major then row-major
    ...     4 D        dynamic values, float32
    ...     2          CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of bytes 2 .. end of data

A frame with a bad CRC is dropped and counted (:attr:`StreamStats.bad_checksum`), the
decoder resynchronises on the next magic; a jump in the frame number counts the frames
lost (:attr:`StreamStats.dropped`). Raw counts become kPa through the per-taxel
:class:`Calibration` (``kPa = gain * (counts - offset)``), kept in a YAML/JSON file.
:class:`ReplaySource` plays a recorded stream file (:class:`StreamRecorder`) back frame by
frame. pyserial (``slipkit[hardware]``) is imported when a serial source opens.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from slipkit.core.config import ConfigError, load_mapping
from slipkit.core.runs import write_json
from slipkit.pivot.interface import N_PADS, TAXEL_COLS, TAXEL_ROWS

__all__ = [
    "TactileReading",
    "TactileSource",
    "Calibration",
    "StreamStats",
    "FrameDecoder",
    "encode_frame",
    "crc16",
    "SerialTactileSource",
    "StreamRecorder",
    "ReplaySource",
]

MAGIC = b"\xa5\x5a"
VERSION = 1
_HEADER = struct.Struct("<BBBBBIQ")  # version, pads, rows, cols, dynamic, frame, time us
#: the largest frame the decoder accepts (a corrupt header cannot make it wait for more)
_MAX_FRAME_BYTES = 8192
_SHAPE = (N_PADS, TAXEL_ROWS, TAXEL_COLS)


@dataclass(frozen=True)
class TactileReading:
    """One sensor sample: taxels in kPa (pads, rows, cols), dynamic channels, time stamp."""

    taxels_kpa: np.ndarray
    dynamic: np.ndarray
    time_s: float
    frame: int


class TactileSource(Protocol):
    """Static arrays and dynamic channels, read once per control period."""

    def read(self) -> TactileReading | None:
        """The newest reading since the last call, or None when none arrived."""
        ...

    def close(self) -> None: ...


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def encode_frame(counts: np.ndarray, dynamic: np.ndarray, frame: int, time_us: int) -> bytes:
    """One frame of raw counts (pads, rows, cols) and dynamic values, with its CRC."""
    counts = np.asarray(counts)
    if counts.ndim != 3:
        raise ConfigError(f"counts has shape {counts.shape}: need (pads, rows, cols)")
    p, r, c = counts.shape
    dyn = np.asarray(dynamic, dtype="<f4").ravel()
    header = _HEADER.pack(VERSION, p, r, c, len(dyn), frame & 0xFFFFFFFF, int(time_us))
    raw = np.clip(np.rint(counts), 0, 0xFFFF).astype("<u2").tobytes()
    body = header + raw + dyn.tobytes()
    return MAGIC + body + struct.pack("<H", crc16(body))


@dataclass
class StreamStats:
    """What the decoder saw: good frames, CRC failures, frames lost by number gaps."""

    frames: int = 0
    bad_checksum: int = 0
    dropped: int = 0
    bad_header: int = 0


@dataclass
class _Raw:
    counts: np.ndarray
    dynamic: np.ndarray
    frame: int
    time_us: int


@dataclass
class FrameDecoder:
    """Bytes in, decoded frames out (resynchronising on the magic after a bad frame)."""

    stats: StreamStats = field(default_factory=StreamStats)
    _buf: bytearray = field(default_factory=bytearray)
    _last_frame: int | None = None

    def feed(self, data: bytes) -> list[_Raw]:
        self._buf += data
        out: list[_Raw] = []
        while True:
            start = self._buf.find(MAGIC)
            if start < 0:
                del self._buf[: max(0, len(self._buf) - 1)]  # keep a possible half magic
                return out
            del self._buf[:start]
            if len(self._buf) < 2 + _HEADER.size:
                return out
            _, p, r, c, d, number, t_us = _HEADER.unpack_from(self._buf, 2)
            size = 2 + _HEADER.size + 2 * p * r * c + 4 * d + 2
            if size > _MAX_FRAME_BYTES or p * r * c == 0:
                self.stats.bad_header += 1
                del self._buf[:2]
                continue
            if len(self._buf) < size:
                return out
            body = bytes(self._buf[2 : size - 2])
            (crc,) = struct.unpack_from("<H", self._buf, size - 2)
            if crc != crc16(body):
                self.stats.bad_checksum += 1
                del self._buf[:2]  # resynchronise on the next magic
                continue
            del self._buf[:size]
            out.append(self._frame(body, p, r, c, d, number, t_us))

    def _frame(self, body: bytes, p, r, c, d, number: int, t_us: int) -> _Raw:
        n0 = _HEADER.size
        counts = np.frombuffer(body, "<u2", p * r * c, n0).reshape(p, r, c).astype(float)
        dyn = np.frombuffer(body, "<f4", d, n0 + 2 * p * r * c).astype(float)
        if self._last_frame is not None:
            gap = (number - self._last_frame - 1) & 0xFFFFFFFF
            if gap < 0x80000000:
                self.stats.dropped += gap
        self._last_frame = number
        self.stats.frames += 1
        return _Raw(counts, dyn, number, t_us)


@dataclass(frozen=True)
class Calibration:
    """Per-taxel calibration: ``kPa = gain * (counts - offset)``, arrays (pads, rows, cols)."""

    offset: np.ndarray
    gain: np.ndarray

    @classmethod
    def identity(cls, gain_kpa_per_count: float = 0.01) -> Calibration:
        return cls(np.zeros(_SHAPE), np.full(_SHAPE, gain_kpa_per_count))

    def __post_init__(self) -> None:
        for name in ("offset", "gain"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != _SHAPE:
                raise ConfigError(f"calibration {name} has shape {a.shape}, expected {_SHAPE}")
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"calibration {name}: every value must be finite")
            object.__setattr__(self, name, a)
        if np.any(self.gain <= 0):
            raise ConfigError("calibration gain: every value must be > 0 kPa per count")

    def apply(self, counts: np.ndarray) -> np.ndarray:
        return self.gain * (np.asarray(counts, dtype=float) - self.offset)

    def counts(self, kpa: np.ndarray) -> np.ndarray:
        """The raw counts a taxel reading ``kpa`` comes from (for emulators and tests)."""
        return np.asarray(kpa, dtype=float) / self.gain + self.offset

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        """A calibration file: ``offset`` and ``gain``, each (pads, rows, cols) nested lists."""
        data = load_mapping(path)
        missing = {"offset", "gain"} - set(data)
        if missing:
            raise ConfigError(f"calibration file {Path(path).name}: missing {sorted(missing)[0]}")
        try:
            offset, gain = np.array(data["offset"], float), np.array(data["gain"], float)
        except (TypeError, ValueError):
            raise ConfigError(
                f"calibration file {Path(path).name}: offset and gain must be nested lists of numbers"
            ) from None
        return cls(offset, gain)

    def save(self, path: str | Path) -> None:
        write_json(Path(path), {"offset": self.offset.tolist(), "gain": self.gain.tolist()})


def _reading(raw: _Raw, calibration: Calibration) -> TactileReading:
    if raw.counts.shape != _SHAPE:
        raise ConfigError(f"tactile frame {raw.frame}: taxels {raw.counts.shape}, need {_SHAPE}")
    return TactileReading(calibration.apply(raw.counts), raw.dynamic, raw.time_us * 1e-6, raw.frame)


class SerialTactileSource:
    """The reference stream reader: frames of the module's format over a serial port
    (any pyserial URL: ``/dev/ttyACM0``, ``loop://``, ``socket://``). ``read`` drains
    what arrived and returns the newest frame without waiting."""

    def __init__(
        self,
        url: str,
        baudrate: int = 921600,
        calibration: Calibration | None = None,
        timeout_s: float = 0.02,
        port: Any = None,
        wait_s: float = 0.0,
    ) -> None:
        if port is None:
            try:
                import serial
            except ImportError as err:  # pragma: no cover - the extra is installed in dev
                raise ConfigError("serial tactile: pip install 'slipkit[hardware]'") from err
            port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout_s)
        self.port = port
        self.calibration = calibration or Calibration.identity()
        self.decoder = FrameDecoder()
        self.timeout_s = timeout_s
        #: with none arrived, wait this long for a frame (0: never wait)
        self.wait_s = wait_s

    @property
    def stats(self) -> StreamStats:
        return self.decoder.stats

    def _drain(self) -> list:
        frames = []
        while self.port.in_waiting:
            frames += self.decoder.feed(self.port.read(self.port.in_waiting))
        return frames

    def read(self) -> TactileReading | None:
        """The newest complete frame that arrived since the last call, or None. Waits at
        most ``wait_s`` when none has (a partial frame stays buffered)."""
        frames = self._drain()
        deadline = time.monotonic() + self.wait_s
        while not frames and time.monotonic() < deadline:
            self.port.timeout = max(deadline - time.monotonic(), 0.0)
            data = self.port.read(1)
            if not data:
                break
            frames = self.decoder.feed(data) + self._drain()
        return _reading(frames[-1], self.calibration) if frames else None

    def close(self) -> None:
        self.port.close()


class StreamRecorder:
    """Append raw frames (the serial format) to a file, for :class:`ReplaySource`."""

    def __init__(self, path: str | Path) -> None:
        self._f = open(path, "wb")  # noqa: SIM115 - closed by close()

    def write(self, frame_bytes: bytes) -> None:
        self._f.write(frame_bytes)

    def close(self) -> None:
        self._f.close()


class ReplaySource:
    """A recorded stream file played back one frame per :meth:`read` (None at its end)."""

    def __init__(self, path: str | Path, calibration: Calibration | None = None) -> None:
        self.decoder = FrameDecoder()
        self.calibration = calibration or Calibration.identity()
        self._frames = self.decoder.feed(Path(path).read_bytes())
        self._next = 0

    @property
    def stats(self) -> StreamStats:
        return self.decoder.stats

    def read(self) -> TactileReading | None:
        if self._next >= len(self._frames):
            return None
        raw, self._next = self._frames[self._next], self._next + 1
        return _reading(raw, self.calibration)

    def close(self) -> None:
        self._frames = []
