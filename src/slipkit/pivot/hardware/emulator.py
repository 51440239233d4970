"""A Robotiq 2F-85 emulator whose fingers are the MuJoCo pivot world's.

:class:`RobotiqRegisters` holds the gripper's register semantics (the map of
:mod:`.robotiq`): a write of rACT 0 resets the status, rACT 1 activates (gSTA 3 at once:
the calibration stroke of a real gripper is not simulated, the world's reset forms the
grasp), rGTO with a position, speed and force becomes the world's next
:class:`~slipkit.pivot.interface.PivotCommand`; a go-to without activation raises fault
0x07; a request after more than ``watchdog_s`` of silence raises fault 0x09 (cleared by
the next go-to). The status echoes the request, reports the fingers' position (the
world's ``grip_closing``, as the gripper's byte), a current proportional to the grip
force (``current_ma_per_n``) and gOBJ (moving, contact while closing or opening, at the
request).

:class:`ModbusEmulator` serves those registers with pymodbus on loopback: Modbus TCP, or
Modbus RTU on a pseudo-terminal joined by :class:`PtyCable` (a null-modem cable between
two ptys: the emulator opens one end, the driver the other). :class:`TcpCable` is a
loopback proxy for TCP. Both cables can be pulled (:meth:`cut`) and plugged back
(:meth:`restore`), as a technician pulls a connector mid-trial.

:class:`EmulatedRig` is the "hardware" of the hardware-in-the-loop runs: a
:class:`~slipkit.pivot.world.PivotWorld` behind the emulator, stepped once per control
period by its clock (:meth:`EmulatedRig.tick`); each period's taxels go out as a frame of
the tactile stream format on a pty (or are read in-process), the arm and the IMU are read
in-process from the world's delivered observation. The driver talks to it only over Modbus
and cannot tell it from a gripper.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import math
import os
import select
import socket
import threading
import time
import tty
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError
from slipkit.pivot.hardware.backend import HardwarePivot, PeriodicClock
from slipkit.pivot.hardware.robotiq import (
    ACTION_REGISTER,
    N_REGISTERS,
    OBJ_AT_REQUEST,
    OBJ_CONTACT_CLOSING,
    OBJ_CONTACT_OPENING,
    OBJ_MOVING,
    STA_ACTIVE,
    STA_RESET,
    STATUS_REGISTER,
    GripperRequest,
    GripperStatus,
    RobotiqConfig,
    RobotiqGripper,
    decode_request,
    encode_request,
    encode_status,
)
from slipkit.pivot.hardware.tactile import (
    Calibration,
    SerialTactileSource,
    TactileReading,
    encode_frame,
)
from slipkit.pivot.interface import CLOSING_MAX, CONTROL_DT_S, PivotCommand, PivotObservation
from slipkit.pivot.world import PivotWorld, PivotWorldConfig

__all__ = [
    "RobotiqRegisters",
    "ModbusEmulator",
    "TcpCable",
    "PtyCable",
    "EmulatedRig",
    "free_port",
    "RigTactile",
    "RigArm",
    "emulated_backend",
]

_LOOPBACK = "127.0.0.1"
#: the emulated tactile board's counts: 0.01 kPa each (the world's 0.1 kPa steps exactly)
TACTILE_CALIBRATION = Calibration.identity(0.01)


class RobotiqRegisters:
    """The gripper's registers and status transitions (thread-safe)."""

    def __init__(self, watchdog_s: float = 1.0, current_ma_per_n: float = 10.0) -> None:
        self.watchdog_s = watchdog_s
        self.current_ma_per_n = current_ma_per_n
        self._lock = threading.Lock()
        self._request = GripperRequest()
        self._status = GripperStatus(False, False, STA_RESET, OBJ_MOVING, 0, 0, 0.0, 0.0)
        self._pending: GripperRequest | None = None
        self._last_seen = time.monotonic()
        self.requests = 0

    @property
    def request(self) -> GripperRequest:
        """The robot's last request (what the gripper is doing)."""
        with self._lock:
            return self._request

    def _heard(self) -> None:
        now = time.monotonic()
        if now - self._last_seen > self.watchdog_s:
            self._status = dataclasses.replace(self._status, fault=0x09)
        self._last_seen = now
        self.requests += 1

    def write(self, words: list[int]) -> None:
        """The robot wrote the three output registers."""
        req = decode_request(words)
        with self._lock:
            self._heard()
            s = self._status
            if not req.activate:
                s = dataclasses.replace(s, activated=False, go_to=False, activation=STA_RESET)
                fault = 0x07 if req.go_to else 0
                s = dataclasses.replace(s, fault=fault)
            else:
                s = dataclasses.replace(s, activated=True, activation=STA_ACTIVE, go_to=req.go_to)
                if req.go_to:
                    s = dataclasses.replace(s, position_request_echo=req.position, fault=0)
                    self._pending = req
            self._request, self._status = req, s

    def request_words(self) -> list[int]:
        with self._lock:
            self._heard()
            return encode_request(self._request)

    def status_words(self) -> list[int]:
        with self._lock:
            self._heard()
            return encode_status(self._status)

    def take_command(self) -> PivotCommand | None:
        """The go-to written since the last call, as the world's command (None: none)."""
        with self._lock:
            req, self._pending = self._pending, None
        if req is None:
            return None
        return PivotCommand(grip_position=req.position, grip_speed=req.speed, grip_force=req.force)

    def hold(self, position: int) -> None:
        """The state after the world's reset: activated, holding at ``position``."""
        req = GripperRequest(activate=True, go_to=True, position=int(position))
        with self._lock:
            self._request, self._pending = req, None
            self._status = GripperStatus(
                True, True, STA_ACTIVE, OBJ_CONTACT_CLOSING, 0, req.position, 0.0, 0.0
            )

    def observe(self, grip_closing: float, force_n: float, moving: bool) -> None:
        """The fingers' state after a world step."""
        with self._lock:
            s, target = self._status, self._request.position
            if moving:
                obj = OBJ_MOVING
            elif abs(grip_closing - target) <= 1.0:
                obj = OBJ_AT_REQUEST
            else:
                obj = OBJ_CONTACT_CLOSING if grip_closing < target else OBJ_CONTACT_OPENING
            self._status = dataclasses.replace(
                s,
                object_detection=obj,
                position=float(grip_closing),
                current_ma=self.current_ma_per_n * float(force_n),
            )


def free_port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind((_LOOPBACK, 0))
        return int(s.getsockname()[1])


class _LoopThread:
    """An asyncio loop in a daemon thread (the pymodbus server runs there)."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def run(self, coro, timeout_s: float = 5.0) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout_s)

    def stop(self) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=2.0)
        self.loop.close()


class ModbusEmulator:
    """:class:`RobotiqRegisters` served over Modbus TCP (loopback) or RTU (a serial port)."""

    def __init__(
        self,
        registers: RobotiqRegisters,
        transport: str = "tcp",
        port: int | str = 0,
        baudrate: int = 115200,
    ) -> None:
        if transport not in ("tcp", "rtu"):
            raise ConfigError(f"transport = {transport!r}: allowed 'tcp' or 'rtu'")
        self.registers = registers
        self.transport = transport
        self.port = (port or free_port()) if transport == "tcp" else str(port)
        self.baudrate = baudrate
        self._loop: _LoopThread | None = None
        self._server: Any = None

    def _device(self) -> Any:
        from pymodbus.constants import ExcCodes
        from pymodbus.simulator import DataType, SimData, SimDevice

        regs = self.registers

        async def action(fc, start, address, count, registers, values):
            if fc in (16, 6) and values is not None:
                if address != ACTION_REGISTER:
                    return ExcCodes.ILLEGAL_ADDRESS
                words = regs.request_words()
                words[: len(values)] = list(values)
                regs.write(words)
            elif fc == 4:
                registers[:N_REGISTERS] = regs.status_words()
            elif fc == 3:
                registers[:N_REGISTERS] = regs.request_words()
            return None

        bits = [SimData(0, count=16, values=False, datatype=DataType.BITS)]
        hr = [SimData(ACTION_REGISTER, count=N_REGISTERS, values=0, datatype=DataType.REGISTERS)]
        ir = [SimData(STATUS_REGISTER, count=N_REGISTERS, values=0, datatype=DataType.REGISTERS)]
        return SimDevice(0, simdata=(bits, bits, hr, ir), action=action)

    def start(self) -> ModbusEmulator:
        from pymodbus.server import ModbusSerialServer, ModbusTcpServer

        self._loop = _LoopThread()
        device = self._device()

        async def make():
            if self.transport == "tcp":
                server = ModbusTcpServer(device, address=(_LOOPBACK, self.port))
            else:
                server = ModbusSerialServer(
                    device, port=self.port, baudrate=self.baudrate, timeout=0.05
                )
            await server.serve_forever(background=True)
            return server

        self._server = self._loop.run(make())
        return self

    def stop(self) -> None:
        if self._loop is None:
            return
        with contextlib.suppress(Exception):
            self._loop.run(self._server.shutdown(), timeout_s=2.0)
        self._loop.stop()
        self._loop = None


class TcpCable:
    """A loopback TCP proxy in front of the emulator that can be pulled and plugged back."""

    def __init__(self, target_port: int) -> None:
        self.target = (_LOOPBACK, target_port)
        self.port = free_port()
        self._up = threading.Event()
        self._up.set()
        self._stop = threading.Event()
        self._listener = socket.create_server((_LOOPBACK, self.port))
        self._listener.settimeout(0.05)
        self._pairs: list[tuple[socket.socket, socket.socket]] = []
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                client, _ = self._listener.accept()
            except OSError:
                continue
            if not self._up.is_set():
                client.close()  # the cable is out: the connection dies
                continue
            upstream = socket.create_connection(self.target, timeout=1.0)
            self._pairs.append((client, upstream))
            threading.Thread(target=self._pump, args=(client, upstream), daemon=True).start()

    def _pump(self, a: socket.socket, b: socket.socket) -> None:
        socks = [a, b]
        try:
            while self._up.is_set() and not self._stop.is_set():
                ready, _, _ = select.select(socks, [], [], 0.02)
                for s in ready:
                    data = s.recv(4096)
                    if not data:
                        return
                    (b if s is a else a).sendall(data)
        except OSError:
            pass
        finally:
            for s in socks:
                with contextlib.suppress(OSError):
                    s.close()

    def cut(self) -> None:
        """Pull the cable: open connections die, new ones are refused."""
        self._up.clear()

    def restore(self) -> None:
        self._up.set()

    def close(self) -> None:
        self._stop.set()
        self._up.clear()
        self._thread.join(timeout=1.0)
        self._listener.close()


class PtyCable:
    """A null-modem cable between two pseudo-terminals: the emulator opens
    :attr:`device_path`, the driver :attr:`driver_path`; bytes cross while plugged in."""

    def __init__(self) -> None:
        self._ends = []
        paths = []
        for _ in range(2):
            master, slave = os.openpty()
            tty.setraw(slave)
            self._ends.append((master, slave))
            paths.append(os.ttyname(slave))
        self.device_path, self.driver_path = paths
        self._up = threading.Event()
        self._up.set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pump, daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        (ma, _), (mb, _) = self._ends
        while not self._stop.is_set():
            ready, _, _ = select.select([ma, mb], [], [], 0.02)
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                if self._up.is_set():
                    os.write(mb if fd == ma else ma, data)

    def cut(self) -> None:
        self._up.clear()

    def restore(self) -> None:
        self._up.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        for master, slave in self._ends:
            for fd in (master, slave):
                with contextlib.suppress(OSError):
                    os.close(fd)


class EmulatedRig:
    """A pivot world behind a Robotiq emulator and a tactile board, with in-process arm
    and IMU.

    ``transport``: "tcp" (the driver connects to :attr:`gripper_port` on loopback, through a
    pullable :class:`TcpCable`) or "rtu" (the driver opens :attr:`gripper_serial_port`, a
    pty joined to the emulator's by a :class:`PtyCable`). ``tactile``: "serial" (each
    period's taxels and dynamic channels go out as a frame of the tactile stream format on
    the pty :attr:`tactile_port`) or "inprocess" (:class:`RigTactile` reads them directly).
    """

    def __init__(
        self,
        world_config: PivotWorldConfig | None = None,
        transport: str = "tcp",
        tactile: str = "serial",
    ):
        if tactile not in ("serial", "inprocess"):
            raise ConfigError(f"tactile = {tactile!r}: allowed 'serial' or 'inprocess'")
        self.world = PivotWorld(world_config)
        self.registers = RobotiqRegisters()
        self.transport = transport
        self.tactile = tactile
        self._frame = 0
        if tactile == "serial":  # the tactile board: frames on a pty the backend opens
            self._tactile_fd, self._tactile_slave = os.openpty()
            tty.setraw(self._tactile_slave)
            os.set_blocking(self._tactile_fd, False)
            self.tactile_port = os.ttyname(self._tactile_slave)
            self.frames_dropped = 0
        self._arm: dict[str, Any] = {}
        self.obs: PivotObservation | None = None
        self._prev_closing = 0.0
        if transport == "tcp":
            self.emulator = ModbusEmulator(self.registers, "tcp").start()
            self.cable: TcpCable | PtyCable = TcpCable(int(self.emulator.port))
            self.gripper_port = self.cable.port
        else:
            self.cable = PtyCable()
            self.emulator = ModbusEmulator(self.registers, "rtu", self.cable.device_path).start()
            self.gripper_serial_port = self.cable.driver_path

    # ------------------------------------------------------------------ the rig's side
    def reset(self, seed: int | None, ee_angle_deg: float, obj=None) -> None:
        """The scripted reset: the world forms its firm hold; the gripper is activated and
        holding (its request the world's hold position)."""
        kwargs = {} if obj is None else {"object": obj}
        self.obs = self.world.reset(seed=seed, ee_angle_deg=ee_angle_deg, **kwargs)
        hold = self.world.closing_for_force(self.world.config.hold_force_n)
        self.registers.hold(hold)
        self._arm = {}
        self._observe()

    def tick(self) -> None:
        """One control period of the world, with the commands written since the last one."""
        grip = self.registers.take_command()
        kwargs = {} if grip is None else dataclasses.asdict(grip)
        kwargs = {k: v for k, v in kwargs.items() if v is not None}
        kwargs.update(self._arm)
        self._arm = {}
        self.obs = self.world.step(PivotCommand(**kwargs) if kwargs else None)
        self._observe()

    def _observe(self) -> None:
        obs = self.obs
        force = float(np.max(self.world.ground_truth().normal_force_n))
        moving = abs(obs.grip_closing - self._prev_closing) > 0.5
        self._prev_closing = obs.grip_closing
        self.registers.observe(min(max(obs.grip_closing, 0.0), CLOSING_MAX), force, moving)
        if self.tactile == "serial":
            self._send_tactile(obs)

    def _send_tactile(self, obs: PivotObservation) -> None:
        """The world's taxels as the tactile board's frame (:data:`TACTILE_CALIBRATION`
        counts); dropped, as by a sensor, when the reader lets the port's buffer fill."""
        counts = TACTILE_CALIBRATION.counts(obs.taxels_kpa)
        frame = encode_frame(counts, obs.dynamic, self._frame, round(obs.time_s * 1e6))
        self._frame += 1
        try:
            os.write(self._tactile_fd, frame)
        except BlockingIOError:
            self.frames_dropped += 1

    def ground_truth(self):
        return self.world.ground_truth()

    # ------------------------------------------------------------------ in-process sources
    def read_tactile(self) -> TactileReading:
        o = self.obs
        return TactileReading(o.taxels_kpa.copy(), o.dynamic.copy(), o.time_s, 0)

    def arm_angle_deg(self) -> float:
        return float(self.obs.ee_angle_deg)

    def command_arm(self, ee_angle_deg=None, ee_position_m=None) -> None:
        if ee_angle_deg is not None:
            self._arm["ee_angle_deg"] = float(ee_angle_deg)
        if ee_position_m is not None:
            self._arm["ee_position_m"] = tuple(ee_position_m)

    def accelerometer(self) -> np.ndarray:
        return self.obs.accelerometer_m_s2.copy()

    def close(self) -> None:
        self.emulator.stop()
        self.cable.close()
        if self.tactile == "serial":
            for fd in (self._tactile_fd, self._tactile_slave):
                with contextlib.suppress(OSError):
                    os.close(fd)


class RigTactile:
    """The rig's taxels and dynamic channels as a :class:`~.tactile.TactileSource`."""

    def __init__(self, rig: EmulatedRig) -> None:
        self.rig = rig

    def read(self) -> TactileReading | None:
        return self.rig.read_tactile()

    def close(self) -> None:
        pass


class RigArm:
    """The rig's end-effector as a :class:`~.ur.PivotArm`."""

    def __init__(self, rig: EmulatedRig) -> None:
        self.rig = rig

    def ee_angle_deg(self) -> float:
        return self.rig.arm_angle_deg()

    def tcp_pose(self) -> tuple[float, ...]:
        home = self.rig.world.config.arm.home_position_m
        return (*home, 0.0, math.radians(self.rig.arm_angle_deg()), 0.0)

    def move(self, ee_angle_deg=None, ee_position_m=None) -> None:
        self.rig.command_arm(ee_angle_deg, ee_position_m)

    def stop(self) -> None:
        self.rig.command_arm(self.rig.arm_angle_deg(), None)

    def protective_stopped(self) -> bool:
        return False


def emulated_backend(
    rig: EmulatedRig, gripper: RobotiqConfig | None = None, period_s: float = CONTROL_DT_S
) -> HardwarePivot:
    """The hardware backend over ``rig``: its gripper reached over Modbus (TCP through the
    rig's cable, or RTU on its pty), its tactile, arm and IMU in-process, its clock
    stepping the world once per period."""
    base = gripper or RobotiqConfig()
    if rig.transport == "tcp":
        cfg = dataclasses.replace(base, transport="tcp", host=_LOOPBACK, port=rig.gripper_port)
    else:
        cfg = dataclasses.replace(base, transport="rtu", serial_port=rig.gripper_serial_port)
    driver = RobotiqGripper(cfg)
    driver.connect()
    if rig.tactile == "serial":
        tactile = SerialTactileSource(
            rig.tactile_port, calibration=TACTILE_CALIBRATION, wait_s=period_s / 2
        )
    else:
        tactile = RigTactile(rig)
    return HardwarePivot(
        rig.world.config,
        driver,
        tactile,
        RigArm(rig),
        PeriodicClock(period_s, on_tick=rig.tick),
        reset_hold=rig.reset,
        imu=rig.accelerometer,
        truth=rig.ground_truth,
    )
