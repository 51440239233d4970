"""The Robotiq driver against the emulator over Modbus TCP and RTU (loopback and ptys),
and full pivot trials driver -> Modbus -> emulator -> MuJoCo against the in-process run."""

from __future__ import annotations

import pytest

from slipkit.core.config import ConfigError
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.experiments.episode import START_DEG, EndRules, TrialSpec, run_episode
from slipkit.pivot.hardware.emulator import (
    EmulatedRig,
    ModbusEmulator,
    RobotiqRegisters,
    emulated_backend,
)
from slipkit.pivot.hardware.robotiq import (
    GripperRequest,
    GripperStatus,
    LinkError,
    RobotiqConfig,
    RobotiqGripper,
    decode_request,
    decode_status,
    encode_request,
    encode_status,
)
from slipkit.pivot.world import PivotWorld, PivotWorldConfig


def test_register_map_is_robotiqs():
    # the manual's example: activate + go to, position 0, full speed and force
    assert encode_request(GripperRequest(True, True, position=0, speed=255, force=255)) == [
        0x0900,
        0x0000,
        0xFFFF,
    ]
    # the manual's status example 0xF900 0x0000 0x0D00: activated, go-to, gOBJ 3, gSTA 3, pos 13
    s = decode_status([0xF900, 0x0000, 0x0D00])
    assert (s.activated, s.go_to, s.activation, s.object_detection) == (True, True, 3, 3)
    assert s.position == 13.0 and s.fault == 0
    s2 = GripperStatus(True, True, 3, 2, 0x0E, 200, 123.0, 450.0)
    assert decode_status(encode_status(s2)) == s2
    r = GripperRequest(True, True, False, 211, 17, 99)
    assert decode_request(encode_request(r)) == r
    with pytest.raises(ConfigError, match="position = 256"):
        GripperRequest(position=256)


def test_driver_over_tcp_activation_faults_and_lost_link():
    regs = RobotiqRegisters()
    em = ModbusEmulator(regs, "tcp").start()
    driver = RobotiqGripper(RobotiqConfig(port=int(em.port), timeout_s=0.05))
    try:
        driver.connect()
        # a go-to without activation: fault 0x07, as the manual says
        driver._write(GripperRequest(activate=False, go_to=True, position=10))
        assert driver.read_status().fault == 0x07
        status = driver.activate()
        assert status.ready and status.fault == 0
        assert driver.command(140, 200, 30)
        s = driver.status()
        assert s.position_request_echo == 140 and s.go_to
        cmd = regs.take_command()
        assert (cmd.grip_position, cmd.grip_speed, cmd.grip_force) == (140, 200, 30)
        assert regs.take_command() is None  # one write, one command
    finally:
        em.stop()
    # the server is gone: the status says so (NaN position), a command is kept, not lost
    assert not driver.status().link_ok
    assert driver.command(200) is False and driver.last_request.position == 200
    with pytest.raises(LinkError, match="no answer"):
        driver.read_status()
    driver.close()


def _spec(cfg: PivotWorldConfig, seed: int) -> TrialSpec:
    return TrialSpec(
        seed=seed,
        object=cfg.object,
        object_set="hil",
        target_deg=90.0,
        open_force_n=1.5,
        command_latency_s=cfg.gripper.command_latency_s,
        sensing_delay_steps=cfg.sensing_delay_steps,
        initial_deg=START_DEG,
    )


@pytest.fixture(scope="module")
def in_process():
    cfg = PivotWorldConfig()
    ref = run_episode(PivotWorld(cfg), ReactiveClose(), _spec(cfg, 3), EndRules(), keep_trace=True)
    return cfg, ref


@pytest.mark.parametrize("transport", ["tcp", "rtu"])
def test_trial_over_modbus_matches_in_process(in_process, transport):
    cfg, ref = in_process
    rig = EmulatedRig(cfg, transport)
    backend = emulated_backend(rig)
    try:
        got = run_episode(backend, ReactiveClose(), _spec(cfg, 3), EndRules(), keep_trace=True)
    finally:
        backend.close()
        rig.close()
    assert ref.final_deg > 60.0 and not ref.dropped  # the trial pivoted
    assert abs(got.final_deg - ref.final_deg) < 1.0
    assert got.fault == "" and not got.dropped
    # lock-step: the same frames, the same true angle in every one (to 1e-6 deg)
    assert len(got.trace) == len(ref.trace)
    assert max(abs(a[1] - b[1]) for a, b in zip(got.trace, ref.trace, strict=True)) < 1e-6
    # the taxels came as the tactile board's frames over a pty: every one, none corrupt
    stats = backend.tactile.stats
    assert stats.frames == len(backend.timing.periods_s) + 1
    assert stats.bad_checksum == 0 and stats.dropped == 0 and rig.frames_dropped == 0
    # the commands went through the driver every frame from the opening on (the loop's
    # timing is measured in benchmarks/bench_hil.py, not asserted here)
    assert len(backend.timing.periods_s) > 50
    assert len(backend.timing.round_trip_s) > len(backend.timing.periods_s) // 2


@pytest.mark.parametrize("transport", ["tcp", "rtu"])
def test_pulled_link_mid_slip_closes_safely_and_reconnects(in_process, transport):
    cfg, _ = in_process
    rig = EmulatedRig(cfg, transport)
    backend = emulated_backend(rig)
    state = {"cut_at": None, "frames": 0}

    def pull_cable(obs, truth, diag):
        state["frames"] += 1
        if state["cut_at"] is None and truth.angle_deg > 25.0:
            rig.cable.cut()  # mid-slip
            state["cut_at"] = state["frames"]
        elif state["cut_at"] is not None and state["frames"] == state["cut_at"] + 8:
            rig.cable.restore()

    try:
        result = run_episode(
            backend, ReactiveClose(), _spec(cfg, 3), EndRules(), on_frame=pull_cable
        )
    finally:
        backend.close()
        rig.close()
    assert state["cut_at"] is not None
    assert result.fault.startswith("supervisor: grip_closing = nan"), result.fault
    assert backend.gripper.reconnects >= 1
    whats = [what for _, what in backend.link_log]
    assert whats[0] == "gripper link lost: arm stopped"
    assert any(w.startswith("gripper link back") for w in whats[1:])
    # the safe close reached the gripper once the link was back, and the bar stopped
    assert rig.registers.request.position == 255
    assert not result.dropped
    truth = rig.world.ground_truth()
    assert abs(truth.angular_velocity_deg_s) < 5.0


def test_a_gripper_not_ready_after_the_reset_is_refused_not_reactivated():
    rig = EmulatedRig(PivotWorldConfig(), "tcp", tactile="inprocess")
    backend = emulated_backend(rig)

    def reset_then_power_cycle(seed, ee_angle_deg, obj):
        rig.reset(seed, ee_angle_deg, obj)
        rig.registers.write([0, 0, 0])  # the gripper lost its activation

    backend.reset_hold = reset_then_power_cycle
    try:
        with pytest.raises(LinkError, match=r"not ready after the reset \(gSTA 0, no fault\)"):
            backend.reset(seed=0, ee_angle_deg=10.0)
        assert not rig.registers.request.activate  # nobody re-activated it behind our back
    finally:
        backend.close()
        rig.close()
