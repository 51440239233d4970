"""Tactile sources (serial frames over pyserial's loop://, replay, calibration) and the UR
arm against a fake of ur-rtde's RTDE interfaces."""

from __future__ import annotations

import math

import numpy as np
import pytest
import serial

from slipkit.core.config import ConfigError
from slipkit.pivot.hardware.tactile import (
    Calibration,
    ReplaySource,
    SerialTactileSource,
    StreamRecorder,
    crc16,
    encode_frame,
)
from slipkit.pivot.hardware.ur import ArmFault, URArm, URConfig

SHAPE = (2, 7, 4)


def _frame(i: int, rng) -> tuple[np.ndarray, np.ndarray, bytes]:
    counts = rng.integers(0, 4000, SHAPE)
    dyn = rng.uniform(0, 40, 2).astype(np.float32)
    return counts, dyn, encode_frame(counts, dyn, i, 10_000 * i)


def test_crc_is_ccitt_false():
    assert crc16(b"123456789") == 0x29B1  # the catalogue check value of CRC-16/CCITT-FALSE


def test_serial_stream_decodes_detects_bad_checksum_and_drops():
    rng = np.random.default_rng(0)
    cal = Calibration(np.full(SHAPE, 100.0), np.full(SHAPE, 0.02))
    port = serial.serial_for_url("loop://", timeout=0.05)
    source = SerialTactileSource("loop://", calibration=cal, port=port)
    counts, dyn, data = _frame(0, rng)
    port.write(data)
    r = source.read()
    assert r.frame == 0 and r.time_s == 0.0
    np.testing.assert_allclose(r.taxels_kpa, 0.02 * (counts - 100.0))
    np.testing.assert_allclose(r.dynamic, dyn, rtol=1e-6)
    # a corrupted frame (one taxel byte flipped) is refused; the next good one is read
    _, _, bad = _frame(1, rng)
    bad = bytearray(bad)
    bad[25] ^= 0xFF
    counts2, _, good = _frame(2, rng)
    port.write(bytes(bad) + b"\x00\x17noise" + good)
    r = source.read()
    assert r.frame == 2 and source.stats.bad_checksum == 1
    np.testing.assert_allclose(r.taxels_kpa, 0.02 * (counts2 - 100.0))
    # frames 3..5 lost on the wire: counted as dropped (frame 1 was dropped by its CRC)
    port.write(_frame(6, rng)[2])
    assert source.read().frame == 6
    assert source.stats.dropped == 1 + 3 and source.stats.frames == 3
    # nothing new: None within the timeout
    assert source.read() is None
    # several frames waiting: the newest one
    port.write(_frame(7, rng)[2] + _frame(8, rng)[2])
    assert source.read().frame == 8
    source.close()


def test_replay_and_calibration_file(tmp_path):
    rng = np.random.default_rng(1)
    rec = StreamRecorder(tmp_path / "session.bin")
    sent = [_frame(i, rng) for i in range(5)]
    for _, _, data in sent:
        rec.write(data)
    rec.close()
    cal = Calibration(rng.uniform(0, 50, SHAPE), rng.uniform(0.005, 0.02, SHAPE))
    cal.save(tmp_path / "cal.json")
    loaded = Calibration.load(tmp_path / "cal.json")
    np.testing.assert_allclose(loaded.gain, cal.gain)
    replay = ReplaySource(tmp_path / "session.bin", loaded)
    for i, (counts, _, _) in enumerate(sent):
        r = replay.read()
        assert r.frame == i and math.isclose(r.time_s, 0.01 * i)
        np.testing.assert_allclose(r.taxels_kpa, cal.gain * (counts - cal.offset))
    assert replay.read() is None
    (tmp_path / "bad.json").write_text('{"offset": [[1, 2]], "gain": 1}')
    with pytest.raises(ConfigError, match="offset has shape"):
        Calibration.load(tmp_path / "bad.json")


class FakeReceive:
    """ur-rtde's RTDEReceiveInterface, in-process."""

    def __init__(self) -> None:
        self.q = [0.0, -1.57, 1.57, -1.57, -1.57, math.radians(30.0)]
        self.pose = [0.4, -0.1, 0.5, 0.0, 3.14, 0.0]
        self.protective = False

    def getActualQ(self):
        return list(self.q)

    def getActualTCPPose(self):
        return list(self.pose)

    def isProtectiveStopped(self):
        return self.protective

    def isEmergencyStopped(self):
        return False


class FakeControl:
    """ur-rtde's RTDEControlInterface: moves complete at once; a protective stop refuses."""

    def __init__(self, receive: FakeReceive) -> None:
        self.r, self.calls = receive, []

    def moveJ(self, q, speed, accel, asynchronous):
        self.calls.append(("moveJ", speed, accel, asynchronous))
        if self.r.protective:
            return False
        self.r.q = list(q)
        return True

    def moveL(self, pose, speed, accel, asynchronous):
        self.calls.append(("moveL", speed, accel, asynchronous))
        self.r.pose = list(pose)
        return True

    def stopJ(self, a, asynchronous):
        self.calls.append(("stopJ", a))

    def stopL(self, a, asynchronous):
        self.calls.append(("stopL", a))


def test_ur_arm_against_fake_rtde():
    recv = FakeReceive()
    ctrl = FakeControl(recv)
    arm = URArm(URConfig(wrist3_zero_deg=20.0, wrist3_sign=-1), control=ctrl, receive=recv)
    # a = sign * (wrist 3 - zero): 30 deg wrist, zero 20, sign -1 -> -10 deg
    assert math.isclose(arm.ee_angle_deg(), -10.0, abs_tol=1e-9)
    arm.move(ee_angle_deg=45.0)
    assert math.isclose(arm.ee_angle_deg(), 45.0, abs_tol=1e-9)
    assert math.isclose(math.degrees(recv.q[5]), 20.0 - 45.0, abs_tol=1e-9)
    assert ctrl.calls[-1] == ("moveJ", 1.0, 1.4, True)  # asynchronous: the loop keeps its period
    arm.move(ee_position_m=(0.2, -0.1, 0.5))
    assert arm.tcp_pose()[:3] == (0.2, -0.1, 0.5) and arm.tcp_pose()[3:] == (0.0, 3.14, 0.0)
    arm.stop()
    assert ctrl.calls[-2:] == [("stopJ", 2.0), ("stopL", 2.0)]
    with pytest.raises(ConfigError, match="ee_angle_deg"):
        arm.move(ee_angle_deg=math.nan)
    recv.protective = True
    assert arm.protective_stopped()
    with pytest.raises(ArmFault, match="protective stop"):
        arm.move(ee_angle_deg=10.0)


def test_imu_stream_reads_the_newest_accelerometer_frame():
    from slipkit.pivot.hardware.config import ImuStream

    port = serial.serial_for_url("loop://", timeout=0.05)
    imu = ImuStream("loop://", port=port)
    assert np.all(np.isnan(imu()))  # nothing yet
    g = 9.81
    for i, deg in enumerate((30.0, 60.0)):
        a = np.array([g * math.cos(math.radians(deg)), 0.0, g * math.sin(math.radians(deg))])
        port.write(encode_frame(np.zeros((1, 1, 1)), a, i, 0))
    np.testing.assert_allclose(imu(), [g * 0.5, 0.0, g * math.sin(math.radians(60.0))], rtol=1e-6)
    assert imu.decoder.stats.frames == 2
