"""Robotiq 2F-85 / 2F-140 gripper over Modbus TCP or RTU: the register map and the driver.

The register map is Robotiq's published one (2F-85 & 2F-140 instruction manual, "Control"):
the robot writes three *output* registers from ``0x03E8`` (function 16) and reads three
*input* registers from ``0x07D0`` (function 4), device id 9, RTU at 115200 baud 8N1. Each
16-bit register holds two bytes, the first in its high half:

====  ======================================  =========================================
byte  robot output (write, 0x03E8..0x03EA)    gripper input (read, 0x07D0..0x07D2)
====  ======================================  =========================================
0     ACTION REQUEST: rACT bit 0, rGTO bit 3,  GRIPPER STATUS: gACT bit 0, gGTO bit 3,
      rATR bit 4, rARD bit 5                   gSTA bits 4-5, gOBJ bits 6-7
1     reserved                                 reserved
2     reserved                                 FAULT STATUS: gFLT bits 0-3, kFLT 4-7
3     POSITION REQUEST rPR (0 open, 255 shut)  POSITION REQUEST ECHO gPR
4     SPEED rSP                                POSITION gPO
5     FORCE rFR                                CURRENT gCU (x 10 mA)
====  ======================================  =========================================

:class:`RobotiqGripper` writes the action request, reads the status, times out every
request (``timeout_s``), reconnects (``reconnect_attempts`` tries, ``reconnect_backoff_s``
apart) and keeps the newest command to send once the link is back: a command the link
lost is not lost (latest wins). On a lost link :meth:`status` returns a status whose
``link_ok`` is False and whose position is NaN, which the pivot supervisor refuses, so the
controller is replaced by the safe close; the gripper itself holds its last command (a
Robotiq keeps its servo target and raises fault 0x09 after 1 s without communication).
pymodbus is imported when a driver connects (``slipkit[hardware]``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

from slipkit.core.config import ConfigError, param, validate
from slipkit.pivot.interface import CLOSING_MAX

__all__ = [
    "ACTION_REGISTER",
    "STATUS_REGISTER",
    "DEVICE_ID",
    "FAULT_CODES",
    "GripperRequest",
    "GripperStatus",
    "encode_request",
    "decode_request",
    "encode_status",
    "decode_status",
    "RobotiqConfig",
    "RobotiqGripper",
    "LinkError",
]

#: First robot-output register (action request, position, speed, force).
ACTION_REGISTER = 0x03E8
#: First gripper-input register (status, fault, echo, position, current).
STATUS_REGISTER = 0x07D0
#: Robotiq's default Modbus device (slave) id.
DEVICE_ID = 9
#: Registers in each block.
N_REGISTERS = 3

#: gFLT codes of the manual (0: none). 0x05-0x07 are "priority faults", 0x08-0x0B minor
#: faults, 0x0C-0x0F major faults (reset by a new activation).
FAULT_CODES: dict[int, str] = {
    0x00: "no fault",
    0x05: "action delayed: the activation must complete first",
    0x07: "the activation bit must be set before an action",
    0x08: "maximum operating temperature exceeded",
    0x09: "no communication for at least 1 second",
    0x0A: "under minimum operating voltage",
    0x0B: "automatic release in progress",
    0x0C: "internal fault",
    0x0D: "activation fault",
    0x0E: "overcurrent triggered",
    0x0F: "automatic release completed",
}
#: gSTA: 0 reset, 1 activation in progress, 3 activation complete.
STA_RESET, STA_ACTIVATING, STA_ACTIVE = 0, 1, 3
#: gOBJ: 0 moving, 1 stopped on contact while opening, 2 while closing, 3 at the request.
OBJ_MOVING, OBJ_CONTACT_OPENING, OBJ_CONTACT_CLOSING, OBJ_AT_REQUEST = 0, 1, 2, 3


@dataclass(frozen=True)
class GripperRequest:
    """The robot output registers: what the robot asks for."""

    activate: bool = False
    go_to: bool = False
    auto_release: bool = False
    position: int = 0
    speed: int = CLOSING_MAX
    force: int = CLOSING_MAX

    def __post_init__(self) -> None:
        for name in ("position", "speed", "force"):
            v = getattr(self, name)
            if isinstance(v, bool) or not 0 <= int(v) <= CLOSING_MAX or int(v) != v:
                raise ConfigError(f"{name} = {v!r} is out of range: allowed [0, {CLOSING_MAX}]")


@dataclass(frozen=True)
class GripperStatus:
    """The gripper input registers, decoded. ``link_ok`` False: no answer (values NaN)."""

    activated: bool
    go_to: bool
    activation: int  # gSTA
    object_detection: int  # gOBJ
    fault: int  # gFLT
    position_request_echo: int
    position: float  # gPO, counts 0..255 (NaN without a link)
    current_ma: float  # gCU x 10 mA
    link_ok: bool = True

    @property
    def ready(self) -> bool:
        return self.link_ok and self.activation == STA_ACTIVE

    @property
    def fault_text(self) -> str:
        return FAULT_CODES.get(self.fault, f"unknown fault 0x{self.fault:02X}")

    @classmethod
    def lost(cls) -> GripperStatus:
        return cls(False, False, STA_RESET, OBJ_MOVING, 0, 0, math.nan, math.nan, link_ok=False)


def _word(hi: int, lo: int) -> int:
    return ((hi & 0xFF) << 8) | (lo & 0xFF)


def _bytes(words: list[int]) -> list[int]:
    out: list[int] = []
    for w in words:
        out += [(w >> 8) & 0xFF, w & 0xFF]
    return out


def encode_request(req: GripperRequest) -> list[int]:
    """The three output registers of ``req``."""
    action = int(req.activate) | (int(req.go_to) << 3) | (int(req.auto_release) << 4)
    return [_word(action, 0), _word(0, req.position), _word(req.speed, req.force)]


def decode_request(words: list[int]) -> GripperRequest:
    b = _bytes(words)
    return GripperRequest(
        activate=bool(b[0] & 1),
        go_to=bool(b[0] >> 3 & 1),
        auto_release=bool(b[0] >> 4 & 1),
        position=b[3],
        speed=b[4],
        force=b[5],
    )


def encode_status(status: GripperStatus) -> list[int]:
    """The three input registers of ``status`` (position and current rounded to bytes)."""
    s = (
        int(status.activated)
        | (int(status.go_to) << 3)
        | ((status.activation & 3) << 4)
        | ((status.object_detection & 3) << 6)
    )
    pos = int(min(max(round(status.position), 0), CLOSING_MAX))
    cur = int(min(max(round(status.current_ma / 10.0), 0), 255))
    return [_word(s, 0), _word(status.fault & 0x0F, status.position_request_echo), _word(pos, cur)]


def decode_status(words: list[int]) -> GripperStatus:
    b = _bytes(words)
    return GripperStatus(
        activated=bool(b[0] & 1),
        go_to=bool(b[0] >> 3 & 1),
        activation=(b[0] >> 4) & 3,
        object_detection=(b[0] >> 6) & 3,
        fault=b[2] & 0x0F,
        position_request_echo=b[3],
        position=float(b[4]),
        current_ma=10.0 * b[5],
    )


@dataclass(frozen=True)
class RobotiqConfig:
    """How to reach the gripper (``gripper:`` in hw.yaml)."""

    transport: str = param("tcp", choices=("tcp", "rtu"), doc="Modbus TCP or RTU (serial).")
    host: str = param("127.0.0.1", doc="TCP: the gripper's (or its adapter's) address.")
    port: int = param(502, ge=1, le=65535, doc="TCP port.")
    serial_port: str = param("/dev/ttyUSB0", doc="RTU: the serial device (USB/RS-485 adapter).")
    baudrate: int = param(115200, ge=1200, le=4000000, doc="RTU baud rate (Robotiq: 115200).")
    device_id: int = param(DEVICE_ID, ge=0, le=247, doc="Modbus device id (Robotiq: 9).")
    timeout_s: float = param(0.05, unit="s", gt=0.0, le=10.0, doc="Each request's answer deadline.")
    reconnect_attempts: int = param(
        3, ge=0, le=1000, doc="Reconnect tries per failed request before it is reported lost."
    )
    reconnect_backoff_s: float = param(
        0.02, unit="s", ge=0.0, le=10.0, doc="Pause between reconnect tries."
    )
    activation_timeout_s: float = param(
        5.0, unit="s", gt=0.0, le=60.0, doc="Longest wait for gSTA = 3 after activation."
    )

    def __post_init__(self) -> None:
        validate(self)


class LinkError(ConnectionError):
    """The gripper did not answer within the timeout, after the reconnect tries."""


def _client(config: RobotiqConfig) -> Any:
    try:
        from pymodbus.client import ModbusSerialClient, ModbusTcpClient
    except ImportError as err:  # pragma: no cover - the extra is installed in dev
        raise ConfigError(
            "the Robotiq driver needs pymodbus: pip install 'slipkit[hardware]'"
        ) from err
    if config.transport == "tcp":
        return ModbusTcpClient(config.host, port=config.port, timeout=config.timeout_s, retries=0)
    return ModbusSerialClient(
        config.serial_port,
        baudrate=config.baudrate,
        bytesize=8,
        parity="N",
        stopbits=1,
        timeout=config.timeout_s,
        retries=0,
    )


class RobotiqGripper:
    """The Robotiq driver: activation, go-to requests, status, reconnect on a lost link."""

    def __init__(self, config: RobotiqConfig | None = None) -> None:
        self.config = config or RobotiqConfig()
        self._client: Any = None
        self._request = GripperRequest()
        self._unsent = False
        #: counters for the run record: reconnects done, requests that failed
        self.reconnects = 0
        self.failed_requests = 0
        #: the last request found no answer (the next call tries one reconnect)
        self.link_lost = False

    # ------------------------------------------------------------------ link
    def connect(self) -> None:
        """Open the link; raises :class:`LinkError` if the gripper does not answer."""
        if self._client is None:
            self._client = _client(self.config)
        if not self._client.connect():
            raise LinkError(f"gripper: cannot connect over {self._where()}")

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def _where(self) -> str:
        c = self.config
        return f"tcp {c.host}:{c.port}" if c.transport == "tcp" else f"rtu {c.serial_port}"

    def _call(self, fn: str, *args: Any, **kwargs: Any) -> Any:
        """One Modbus request with the reconnect policy; raises :class:`LinkError`.

        A healthy link retries a failed request ``reconnect_attempts`` times, reconnecting
        before each; a link already known lost gets one reconnect and one try per call, so
        the control loop keeps its period while the cable is out.
        """
        from pymodbus.exceptions import ModbusException

        c = self.config
        last = ""
        tries = 1 if self.link_lost else c.reconnect_attempts + 1
        for attempt in range(tries):
            if attempt or self.link_lost:
                self._client.close()
                if attempt:
                    time.sleep(c.reconnect_backoff_s)
                if not self._client.connect():
                    last = "connect refused"
                    continue
            try:
                reply = getattr(self._client, fn)(*args, **kwargs, device_id=c.device_id)
            except (ModbusException, OSError) as err:
                last = str(err) or type(err).__name__
                continue
            if reply.isError():
                last = f"exception response {reply}"
                continue
            if attempt or self.link_lost:
                self.reconnects += 1
            self.link_lost = False
            return reply
        self.failed_requests += 1
        self.link_lost = True
        raise LinkError(f"gripper: no answer over {self._where()} ({last})")

    # ------------------------------------------------------------------ requests
    def _write(self, request: GripperRequest) -> None:
        self._request, self._unsent = request, True
        self._call("write_registers", ACTION_REGISTER, encode_request(request))
        self._unsent = False

    def activate(self) -> GripperStatus:
        """Reset then activate (rACT 0 -> 1) and wait for gSTA = 3."""
        self._write(GripperRequest())
        self._write(GripperRequest(activate=True))
        deadline = time.monotonic() + self.config.activation_timeout_s
        while True:
            status = self.read_status()
            if status.ready:
                return status
            if time.monotonic() > deadline:
                raise LinkError(f"gripper: activation did not complete (gSTA {status.activation})")
            time.sleep(0.01)

    def command(
        self, position: int | None, speed: int | None = None, force: int | None = None
    ) -> bool:
        """A go-to request (None keeps a setting); False when the link lost it (it is
        kept and sent with the next successful request)."""
        r = self._request
        request = GripperRequest(
            activate=True,
            go_to=True,
            position=r.position if position is None else int(position),
            speed=r.speed if speed is None else int(speed),
            force=r.force if force is None else int(force),
        )
        try:
            self._write(request)
        except LinkError:
            return False
        return True

    def sync_request(self) -> GripperRequest:
        """Adopt the gripper's current request (the output registers read back with
        function 3): after a reset made elsewhere, a command that keeps a setting keeps the
        gripper's, not this driver's stale one."""
        reply = self._call("read_holding_registers", ACTION_REGISTER, count=N_REGISTERS)
        self._request, self._unsent = decode_request(list(reply.registers)), False
        return self._request

    def read_status(self) -> GripperStatus:
        reply = self._call("read_input_registers", STATUS_REGISTER, count=N_REGISTERS)
        return decode_status(list(reply.registers))

    def status(self) -> GripperStatus:
        """The status, or :meth:`GripperStatus.lost` when the link is down. A command the
        link lost earlier is sent first."""
        try:
            if self._unsent:
                self._write(self._request)
            return self.read_status()
        except LinkError:
            return GripperStatus.lost()

    @property
    def last_request(self) -> GripperRequest:
        return self._request
