"""The arm side of the pivot task on a Universal Robots arm, through ur-rtde.

:class:`PivotArm` is what the hardware backend needs from an arm: the measured
end-effector angle ``a`` (the paper's rotation of the tool about the grasp axis), the TCP
pose, moves (a new angle, a straight tool move for the transport task), a stop and the
protective-stop status. :class:`URArm` implements it with ur-rtde's
``RTDEControlInterface`` / ``RTDEReceiveInterface`` (injectable: the tests pass fakes, as
lerobot tests its drivers against mocks of the bus). The angle ``a`` is the last wrist
joint's position from its calibrated zero (``wrist3_zero_deg``, ``wrist3_sign``): the
pivot task turns the tool about the grasp axis, which on a UR with the gripper's fingers
closing across the flange is the wrist-3 axis. ur-rtde is imported only when no
interfaces are injected (``slipkit[hardware]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from slipkit.core.config import ConfigError, param, validate

__all__ = ["PivotArm", "URConfig", "URArm", "ArmFault"]


class ArmFault(RuntimeError):
    """The arm refused a move or is stopped (protective or emergency stop)."""


class PivotArm(Protocol):
    """The arm as the pivot backend sees it."""

    def ee_angle_deg(self) -> float: ...

    def tcp_pose(self) -> tuple[float, ...]:
        """(x, y, z in m, rx, ry, rz axis-angle in rad), base frame."""
        ...

    def move(self, ee_angle_deg: float | None = None, ee_position_m=None) -> None: ...

    def stop(self) -> None: ...

    def protective_stopped(self) -> bool: ...


@dataclass(frozen=True)
class URConfig:
    """The UR arm (``arm:`` in hw.yaml)."""

    host: str = param("192.168.1.10", doc="The controller's address (RTDE, port 30004).")
    frequency_hz: float = param(
        500.0, unit="Hz", ge=1.0, le=500.0, doc="RTDE update rate (e-Series 500, CB3 125)."
    )
    wrist3_zero_deg: float = param(
        0.0, unit="deg", ge=-720.0, le=720.0, doc="Wrist-3 position at a = 0 (tool vertical)."
    )
    wrist3_sign: int = param(1, choices=(1, -1), doc="+1: a grows with wrist 3; -1: opposite.")
    joint_speed_rad_s: float = param(
        1.0, unit="rad/s", gt=0.0, le=3.14, doc="moveJ speed for angle changes."
    )
    joint_accel_rad_s2: float = param(
        1.4, unit="rad/s^2", gt=0.0, le=40.0, doc="moveJ acceleration."
    )
    tool_speed_m_s: float = param(0.25, unit="m/s", gt=0.0, le=3.0, doc="moveL speed.")
    tool_accel_m_s2: float = param(1.2, unit="m/s^2", gt=0.0, le=40.0, doc="moveL acceleration.")
    stop_decel: float = param(
        2.0, unit="rad/s^2 | m/s^2", gt=0.0, le=40.0, doc="Deceleration of a stop."
    )

    def __post_init__(self) -> None:
        validate(self)


class URArm:
    """A UR arm through ur-rtde (``control`` / ``receive``: injected interfaces or None)."""

    def __init__(
        self, config: URConfig | None = None, control: Any = None, receive: Any = None
    ) -> None:
        self.config = config or URConfig()
        if control is None or receive is None:
            try:
                import rtde_control
                import rtde_receive
            except ImportError as err:  # pragma: no cover - the extra is installed in dev
                raise ConfigError(
                    "the UR arm needs ur-rtde: pip install 'slipkit[hardware]'"
                ) from err
            c = self.config
            receive = receive or rtde_receive.RTDEReceiveInterface(c.host, c.frequency_hz)
            control = control or rtde_control.RTDEControlInterface(c.host, c.frequency_hz)
        self.control, self.receive = control, receive

    # ------------------------------------------------------------------ state
    def ee_angle_deg(self) -> float:
        q = self.receive.getActualQ()
        c = self.config
        return c.wrist3_sign * (math.degrees(q[5]) - c.wrist3_zero_deg)

    def tcp_pose(self) -> tuple[float, ...]:
        return tuple(float(v) for v in self.receive.getActualTCPPose())

    def protective_stopped(self) -> bool:
        return bool(self.receive.isProtectiveStopped() or self.receive.isEmergencyStopped())

    # ------------------------------------------------------------------ moves
    def _check(self, ok: Any, what: str) -> None:
        if ok is False:
            state = "protective stop" if self.protective_stopped() else "refused"
            raise ArmFault(f"arm: {what} {state}")

    def move(self, ee_angle_deg: float | None = None, ee_position_m=None) -> None:
        """Start a move (asynchronous: the call returns at once, the loop keeps its period):
        the tool to angle ``a`` (moveJ of wrist 3), or the tool to a position (moveL,
        orientation kept)."""
        c = self.config
        if self.protective_stopped():
            raise ArmFault("arm: protective stop; clear it on the teach pendant")
        if ee_angle_deg is not None:
            if not (math.isfinite(ee_angle_deg) and abs(ee_angle_deg) <= 360.0):
                raise ConfigError(f"ee_angle_deg = {ee_angle_deg!r}: allowed [-360, 360] deg")
            q = list(self.receive.getActualQ())
            q[5] = math.radians(c.wrist3_zero_deg + c.wrist3_sign * ee_angle_deg)
            self._check(
                self.control.moveJ(q, c.joint_speed_rad_s, c.joint_accel_rad_s2, True), "moveJ"
            )
        if ee_position_m is not None:
            if len(ee_position_m) != 3 or not all(
                math.isfinite(v) and abs(v) <= 3.0 for v in ee_position_m
            ):
                raise ConfigError(f"ee_position_m = {ee_position_m!r}: need 3 values in [-3, 3] m")
            pose = list(self.receive.getActualTCPPose())
            pose[:3] = [float(v) for v in ee_position_m]
            self._check(
                self.control.moveL(pose, c.tool_speed_m_s, c.tool_accel_m_s2, True), "moveL"
            )

    def stop(self) -> None:
        """Stop any move (joint and tool space) with ``stop_decel``."""
        d = self.config.stop_decel
        self.control.stopJ(d, False)
        self.control.stopL(d, False)

    def close(self) -> None:
        for iface in (self.control, self.receive):
            disconnect = getattr(iface, "disconnect", None)
            if disconnect is not None:
                disconnect()
