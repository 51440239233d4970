"""``hw.yaml``: what the pivot hardware is and how to reach it, and the backend it opens.

:class:`HardwareConfig` holds the gripper link (:class:`~.robotiq.RobotiqConfig`), the
tactile source, the object's accelerometer stream, the UR arm (:class:`~.ur.URConfig`),
the control period, the reset between trials and ``world``: the pivot world config whose
gripper section describes the gripper (stroke, servo stiffness: the touch opening reads
them) and, with ``emulate: true``, the world the emulator simulates. ``hw.yaml`` beside
this module is the documented example. :func:`open_hardware` builds the
:class:`~.backend.HardwarePivot`: over the real devices, or over an
:class:`~.emulator.EmulatedRig` (``emulate: true``: the gripper over Modbus ``tcp`` or
``rtu`` as ``gripper.transport`` says, on loopback or a pty pair).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, from_dict, load_mapping, param, validate
from slipkit.pivot.hardware.backend import HardwarePivot, PeriodicClock
from slipkit.pivot.hardware.emulator import EmulatedRig, emulated_backend
from slipkit.pivot.hardware.robotiq import RobotiqConfig, RobotiqGripper
from slipkit.pivot.hardware.tactile import (
    Calibration,
    FrameDecoder,
    ReplaySource,
    SerialTactileSource,
)
from slipkit.pivot.hardware.ur import URArm, URConfig
from slipkit.pivot.interface import CLOSING_MAX, CONTROL_DT_S
from slipkit.pivot.world import PivotWorldConfig

__all__ = [
    "TactileConfig",
    "ImuConfig",
    "HardwareConfig",
    "EXAMPLE_HW_YAML",
    "load_hardware",
    "open_hardware",
    "ImuStream",
]

#: The documented example hw.yaml.
EXAMPLE_HW_YAML = Path(__file__).parent / "hw.yaml"


@dataclass(frozen=True)
class TactileConfig:
    """The tactile pads (``tactile:`` in hw.yaml)."""

    kind: str = param("serial", choices=("serial", "replay"), doc="A live stream or a file.")
    url: str = param("/dev/ttyACM0", doc="serial: the port or pyserial URL of the stream.")
    baudrate: int = param(921600, ge=1200, le=12000000, doc="serial: baud rate.")
    replay_file: str = param("", doc="replay: a recorded stream file.")
    calibration: str = param("", doc="Per-taxel offset and gain file ('' = 0.01 kPa/count).")
    timeout_frames: int = param(
        3, ge=1, le=100, doc="Periods without a frame before the taxels read NaN (a fault)."
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class ImuConfig:
    """The object's accelerometer, the labels' source (``imu:`` in hw.yaml)."""

    kind: str = param("none", choices=("none", "serial"), doc="none: no labels recorded.")
    url: str = param("/dev/ttyUSB1", doc="serial: frames of the tactile format, 3 float channels.")
    baudrate: int = param(921600, ge=1200, le=12000000, doc="serial: baud rate.")

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class HardwareConfig:
    """The pivot rig: devices, period, reset, and the world that describes (or emulates) it."""

    emulate: bool = param(False, doc="true: the emulator (MuJoCo behind Modbus) is the hardware.")
    gripper: RobotiqConfig = param(RobotiqConfig(), doc="The Robotiq link.")
    tactile: TactileConfig = param(TactileConfig(), doc="The tactile pads.")
    imu: ImuConfig = param(ImuConfig(), doc="The object's accelerometer.")
    arm: URConfig = param(URConfig(), doc="The UR arm.")
    world: PivotWorldConfig = param(
        PivotWorldConfig(), doc="The gripper's description (and the emulated world)."
    )
    period_s: float = param(CONTROL_DT_S, unit="s", ge=0.005, le=0.1, doc="Control period.")
    reset: str = param(
        "human",
        choices=("human", "scripted"),
        doc="Between trials: a person places the object and presses Enter, or a script "
        "(the emulator's reset).",
    )
    hold_closing: int = param(
        CLOSING_MAX, ge=0, le=CLOSING_MAX, doc="Real gripper: the closing value of the firm hold."
    )

    def __post_init__(self) -> None:
        validate(self)
        if abs(self.period_s - CONTROL_DT_S) > 1e-9:
            raise ConfigError(
                f"period_s = {self.period_s:g}: the pivot's controllers and model run at "
                f"{CONTROL_DT_S:g} s (100 Hz); allowed {CONTROL_DT_S:g}"
            )


def load_hardware(path: str | Path) -> HardwareConfig:
    """hw.yaml, validated (errors name the field)."""
    if not Path(path).is_file():
        raise ConfigError(f"--hardware {path}: no such file")
    return from_dict(HardwareConfig, load_mapping(path), "hardware")


class ImuStream:
    """The object's accelerometer over a serial stream of the tactile frame format whose
    three float channels are the specific force in the object frame, m/s^2."""

    def __init__(self, url: str, baudrate: int = 921600, port=None) -> None:
        if port is None:
            import serial

            port = serial.serial_for_url(url, baudrate=baudrate, timeout=0.005)
        self.port, self.decoder = port, FrameDecoder()
        self._last = np.full(3, np.nan)

    def __call__(self) -> np.ndarray:
        waiting = self.port.in_waiting  # never waits: the newest complete frame, if any
        frames = self.decoder.feed(self.port.read(waiting)) if waiting else []
        if frames and len(frames[-1].dynamic) == 3:
            self._last = frames[-1].dynamic.copy()
        return self._last.copy()


def _human_reset(gripper: RobotiqGripper, arm: URArm, hold: int) -> Callable[..., None]:
    def reset(seed, ee_angle_deg, obj) -> None:
        arm.move(ee_angle_deg=ee_angle_deg)
        input(
            f"[hardware] place the object between the fingers (arm at {ee_angle_deg:g} deg), "
            "then press Enter to close"
        )
        gripper.command(hold, CLOSING_MAX, CLOSING_MAX)

    return reset


def open_hardware(cfg: HardwareConfig) -> tuple[HardwarePivot, EmulatedRig | None]:
    """The backend of ``cfg`` (and the rig when it is the emulator); close both after use."""
    if cfg.emulate:
        rig = EmulatedRig(cfg.world, cfg.gripper.transport)
        return emulated_backend(rig, cfg.gripper, cfg.period_s), rig
    t = cfg.tactile
    calibration = Calibration.load(t.calibration) if t.calibration else None
    if t.kind == "serial":
        tactile = SerialTactileSource(t.url, t.baudrate, calibration)
    else:
        tactile = ReplaySource(t.replay_file, calibration)
    gripper = RobotiqGripper(cfg.gripper)
    gripper.connect()
    gripper.activate()
    arm = URArm(cfg.arm)
    imu = ImuStream(cfg.imu.url, cfg.imu.baudrate) if cfg.imu.kind == "serial" else None
    if cfg.reset == "scripted":

        def reset_hold(seed, ee_angle_deg, obj) -> None:
            arm.move(ee_angle_deg=ee_angle_deg)
            gripper.command(cfg.hold_closing, CLOSING_MAX, CLOSING_MAX)

    else:
        reset_hold = _human_reset(gripper, arm, cfg.hold_closing)
    backend = HardwarePivot(
        cfg.world,
        gripper,
        tactile,
        arm,
        PeriodicClock(cfg.period_s),
        reset_hold,
        imu=imu,
        tactile_timeout_frames=t.timeout_frames,
    )
    return backend, None
