"""The pivot world's interface on hardware: gripper, tactile, arm and clock behind ``reset /
step(command) -> observation``, so the episode runner and controllers of simulation run
unchanged (:func:`slipkit.pivot.experiments.episode.run_episode` takes it as its world).

One :meth:`HardwarePivot.step` is one control period: the gripper command goes out over
Modbus (:class:`~.robotiq.RobotiqGripper`), the arm move to the arm
(:class:`~.ur.PivotArm`), the clock waits for the period's deadline, then the backend reads
the gripper status, the newest tactile frame and the arm angle into a
:class:`~slipkit.pivot.interface.PivotObservation`. A lost link gives NaN where the
reading is missing (the gripper position, or the taxels when no tactile frame arrived for
``tactile_timeout_frames``): the safety supervisor refuses it and closes the gripper. The
observation's time is the tactile frame's time stamp since the reset (when the touch was
sensed). :attr:`HardwarePivot.timing` keeps each period's lateness against its deadline
and each command's Modbus round trip.

:meth:`HardwarePivot.ground_truth` is the rig's truth when the hardware is the emulator
(:class:`~.emulator.EmulatedRig`) and otherwise the labels the real robot has: the object
IMU's angle (the paper's accelerometer), NaN for what no sensor measures.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slipkit.core.world import World
from slipkit.pivot.hardware.robotiq import LinkError, RobotiqGripper
from slipkit.pivot.hardware.tactile import TactileReading, TactileSource
from slipkit.pivot.hardware.ur import PivotArm
from slipkit.pivot.interface import (
    CONTROL_DT_S,
    N_PADS,
    TAXEL_COLS,
    TAXEL_ROWS,
    PivotCommand,
    PivotGroundTruth,
    PivotObservation,
)
from slipkit.pivot.sensors.accelerometer import accel_angle_deg, unwrap_deg
from slipkit.pivot.world import PivotWorldConfig

__all__ = ["PeriodicClock", "LoopTiming", "HardwarePivot"]


class PeriodicClock:
    """Deadlines every ``period_s`` from :meth:`start`; :meth:`wait` sleeps to the next
    one (the last half millisecond spun) and returns how late it woke, in s. ``on_tick``
    runs right after each deadline (the emulator's world step)."""

    def __init__(self, period_s: float = CONTROL_DT_S, on_tick: Callable[[], None] | None = None):
        self.period_s = period_s
        self.on_tick = on_tick
        self._next = 0.0

    def start(self) -> None:
        self._next = time.perf_counter() + self.period_s

    def wait(self) -> float:
        while True:
            left = self._next - time.perf_counter()
            if left <= 0:
                break
            if left > 5e-4:
                time.sleep(left - 5e-4)
        late = -left
        if late > self.period_s:  # overran a whole period: restart the grid
            self._next = time.perf_counter()
        self._next += self.period_s
        if self.on_tick is not None:
            self.on_tick()
        return late


@dataclass
class LoopTiming:
    """Per period: lateness of the wake-up against the deadline, and the command's round
    trip (write request + status read over Modbus), in s."""

    lateness_s: list[float] = field(default_factory=list)
    round_trip_s: list[float] = field(default_factory=list)
    periods_s: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        def pct(xs, q):
            return float(np.percentile(xs, q)) if len(xs) else math.nan

        return {
            "frames": len(self.periods_s),
            "period_median_ms": pct(self.periods_s, 50) * 1e3,
            "jitter_p99_ms": pct(np.abs(np.array(self.periods_s) - CONTROL_DT_S), 99) * 1e3
            if self.periods_s
            else math.nan,
            "lateness_p99_ms": pct(self.lateness_s, 99) * 1e3,
            "round_trip_median_ms": pct(self.round_trip_s, 50) * 1e3,
            "round_trip_p99_ms": pct(self.round_trip_s, 99) * 1e3,
        }


_NAN_TAXELS = np.full((N_PADS, TAXEL_ROWS, TAXEL_COLS), np.nan)


class HardwarePivot(World[PivotObservation, PivotCommand, PivotGroundTruth]):
    """The pivot world's interface over a real (or emulated) gripper, tactile pads and arm.

    ``config``: the world config whose gripper section describes this gripper (stroke,
    servo stiffness: the touch opening reads them) and whose arm home is the transport's
    start. ``reset_hold``: called by :meth:`reset` with ``(seed, ee_angle_deg, object)``
    to bring the object into the firm hold (the emulator's scripted reset, or a human
    who places the object and confirms). ``imu``: the object's accelerometer (labels);
    ``truth``: the simulator's ground truth when there is one.
    """

    control_dt_s = CONTROL_DT_S

    def __init__(
        self,
        config: PivotWorldConfig,
        gripper: RobotiqGripper,
        tactile: TactileSource,
        arm: PivotArm,
        clock: PeriodicClock,
        reset_hold: Callable[..., None],
        imu: Callable[[], np.ndarray] | None = None,
        truth: Callable[[], PivotGroundTruth] | None = None,
        tactile_timeout_frames: int = 3,
    ) -> None:
        self.config = config
        self.gripper, self.tactile, self.arm, self.clock = gripper, tactile, arm, clock
        self.reset_hold, self.imu, self._truth = reset_hold, imu, truth
        self.tactile_timeout_frames = tactile_timeout_frames
        self.timing = LoopTiming()
        self._reading: TactileReading | None = None
        self._stale = 0
        self._t0 = 0.0
        self._last_wake = math.nan
        self._obs: PivotObservation | None = None
        self._accel_angle = math.nan
        self._tool: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, position, velocity)
        #: (time s, what) of each gripper link loss and recovery, for the run record
        self.link_log: list[tuple[float, str]] = []
        self._link_ok = True

    # ------------------------------------------------------------------ World
    def reset(self, seed: int | None = None, ee_angle_deg: float = 0.0, **conditions: Any):
        """The firm hold at ``ee_angle_deg`` (``object=``: the object, for the emulator and
        the record), then the first observation; the clock starts here."""
        self.reset_hold(seed, ee_angle_deg, conditions.get("object"))
        status = self.gripper.status()
        if not status.ready:  # never activate here: activation strokes the fingers fully
            state = (
                f"gSTA {status.activation}, {status.fault_text}" if status.link_ok else "no link"
            )
            raise LinkError(f"gripper: not ready after the reset ({state})")
        self.gripper.sync_request()
        self._reading = None
        self._take_tactile()
        self._t0 = self._reading.time_s if self._reading is not None else 0.0
        self.timing = LoopTiming()
        self._accel_angle = math.nan
        self._tool = None
        self.link_log, self._link_ok = [], True
        self.clock.start()
        self._last_wake = time.perf_counter()
        return self._observe(self.gripper.status())

    def step(self, command: PivotCommand | None = None) -> PivotObservation:
        t_send = time.perf_counter()
        if command is not None and command.grip_position is not None:
            self.gripper.command(command.grip_position, command.grip_speed, command.grip_force)
        elif command is not None and (
            command.grip_speed is not None or command.grip_force is not None
        ):
            self.gripper.command(None, command.grip_speed, command.grip_force)
        if command is not None and (
            command.ee_angle_deg is not None or command.ee_position_m is not None
        ):
            self.arm.move(command.ee_angle_deg, command.ee_position_m)
        sent = time.perf_counter() - t_send
        self.timing.lateness_s.append(self.clock.wait())
        wake = time.perf_counter()
        self.timing.periods_s.append(wake - self._last_wake)
        self._last_wake = wake
        t_read = time.perf_counter()
        status = self.gripper.status()
        self._watch_link(status)
        if command is not None and command.grip_position is not None:
            self.timing.round_trip_s.append(sent + time.perf_counter() - t_read)
        self._take_tactile()
        return self._observe(status)

    def ground_truth(self) -> PivotGroundTruth:
        if self._truth is not None:
            return self._truth()
        nan2 = np.full(2, np.nan)
        t = self._obs.time_s if self._obs is not None else 0.0
        return PivotGroundTruth(
            t, self._accel_angle, math.nan, self._accel_angle, nan2, math.nan, nan2, False
        )

    def close(self) -> None:
        self.gripper.close()
        self.tactile.close()
        close_arm = getattr(self.arm, "close", None)
        if close_arm is not None:
            close_arm()

    # ------------------------------------------------------------------ reading
    def _watch_link(self, status) -> None:
        """A lost gripper link stops the arm (a transport must not go on with a gripper out
        of control); the supervisor's safe close goes out once the link is back."""
        t = self._obs.time_s if self._obs is not None else 0.0
        if not status.link_ok and self._link_ok:
            self.link_log.append((t, "gripper link lost: arm stopped"))
            self.arm.stop()
        elif status.link_ok and not self._link_ok:
            self.link_log.append((t, f"gripper link back ({self.gripper.reconnects} reconnects)"))
        self._link_ok = status.link_ok

    def _take_tactile(self) -> None:
        reading = self.tactile.read()
        if reading is None:
            self._stale += 1
        else:
            self._reading, self._stale = reading, 0

    def _observe(self, status) -> PivotObservation:
        r = self._reading
        lost = r is None or self._stale >= self.tactile_timeout_frames
        taxels = _NAN_TAXELS.copy() if lost else np.asarray(r.taxels_kpa, float)
        dynamic = np.full(N_PADS, np.nan) if lost else np.asarray(r.dynamic, float)
        t = (r.time_s - self._t0) if r is not None else 0.0
        accel = self.imu() if self.imu is not None else np.full(3, np.nan)
        if self.imu is not None and np.all(np.isfinite(accel)):
            angle = accel_angle_deg(accel)
            prev = self._accel_angle
            self._accel_angle = angle if math.isnan(prev) else unwrap_deg(angle, prev)
        position, velocity, tool_accel = self._tool_state(t)
        self._obs = PivotObservation(
            time_s=round(t, 9),
            taxels_kpa=taxels,
            dynamic=dynamic,
            ee_angle_deg=float(self.arm.ee_angle_deg()),
            grip_closing=float(status.position),
            accelerometer_m_s2=np.asarray(accel, float),
            tool_position_m=position,
            tool_velocity_m_s=velocity,
            tool_accel_m_s2=tool_accel,
        )
        return self._obs

    def _tool_state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The TCP's position (the arm's reported pose), and its velocity and acceleration
        from the change between frames (zeros on the first frame)."""
        position = np.asarray(self.arm.tcp_pose()[:3], dtype=float)
        velocity, accel = np.zeros(3), np.zeros(3)
        if self._tool is not None and t > self._tool[0]:
            t0, p0, v0 = self._tool
            velocity = (position - p0) / (t - t0)
            accel = (velocity - v0) / (t - t0)
        self._tool = (t, position, velocity)
        return position, velocity, accel
