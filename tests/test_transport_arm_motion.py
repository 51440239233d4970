"""The transport task: the arm's own TCP state in the observation, and the protocol that
does not loosen the grip while the arm accelerates (``slipkit.pivot.control.arm_motion``)."""

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.pivot.control.arm_motion import ArmMotion, ArmMotionConfig
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.drop_guard import DropGuardConfig
from slipkit.pivot.control.protocol import PivotProtocol
from slipkit.pivot.distribution import evaluation_objects
from slipkit.pivot.experiments.episode import EndRules, TrialSpec, run_episode, trial_world
from slipkit.pivot.experiments.evaluation import TransportConfig, carried_objects
from slipkit.pivot.experiments.evaluation import UnseenConfig as _Unseen
from slipkit.pivot.interface import PivotCommand
from slipkit.pivot.world import PivotWorld, PivotWorldConfig


def _obs(t, accel=(0.0, 0.0, 0.0)):
    return SimpleNamespace(time_s=t, tool_accel_m_s2=np.asarray(accel, float))


def test_arm_motion_is_steady_only_steady_s_after_the_acceleration():
    m = ArmMotion(ArmMotionConfig(accel_threshold_m_s2=0.5, steady_s=0.1))
    for k in range(5):  # a still arm: steady all along, never "resumed"
        m.update(_obs(0.01 * k))
        assert m.steady(0.01 * k)
    assert m.t_resumed == -math.inf
    for k in range(5, 30):  # 3 m/s^2 for 0.25 s
        m.update(_obs(0.01 * k, (-3.0, 0.0, 0.0)))
        assert not m.steady(0.01 * k)
    steady_at = None
    for k in range(30, 60):
        m.update(_obs(0.01 * k))
        if steady_at is None and m.steady(0.01 * k):
            steady_at = 0.01 * k
    # the last accelerating frame was t = 0.29 s: steady 0.1 s later, and noted as resumed
    assert steady_at == pytest.approx(0.40, abs=1e-9)
    assert m.t_resumed == pytest.approx(0.40, abs=1e-9)
    assert m.unsteady_s == pytest.approx(0.35, abs=1e-6)
    # below the threshold, a missing or non-finite reading: a still arm
    m.reset()
    for obs in (
        _obs(0.0, (0.4, 0.0, 0.0)),
        SimpleNamespace(time_s=0.01),
        _obs(0.02, (math.nan, 5.0, 0.0)),
    ):
        m.update(obs)
        assert m.steady(obs.time_s)
    disabled = ArmMotion(ArmMotionConfig(enabled=False))
    disabled.update(_obs(0.0, (9.0, 0.0, 0.0)))
    assert disabled.steady(0.0)


def test_the_loop_delay_is_measured_from_where_the_loosening_resumed():
    m = ArmMotion(ArmMotionConfig(steady_s=0.0))
    m.update(_obs(0.20))
    # a still arm: from the opening and the hold's pressure
    assert m.delay_reference(0.20, 95.0, 0.20, 100.0) == (0.20, 100.0)
    m.update(_obs(0.25, (4.0, 0.0, 0.0)))  # the arm speeds up after the opening ...
    assert m.delay_reference(0.25, 90.0, 0.20, 100.0) == (0.20, 100.0)
    m.update(_obs(0.60))  # ... and is steady again: the loosening resumes here, at 80
    assert m.delay_reference(0.60, 80.0, 0.20, 100.0) == (0.60, 80.0)
    m.update(_obs(0.61))
    assert m.delay_reference(0.61, 75.0, 0.20, 100.0) == (0.60, 80.0)


def test_arm_motion_config_refuses_out_of_range_values():
    with pytest.raises(ConfigError, match="accel_threshold_m_s2"):
        ArmMotionConfig(accel_threshold_m_s2=-1.0)
    with pytest.raises(ConfigError, match="controller"):
        TransportConfig(controller="reactive")


def test_the_world_reports_the_arms_trapezoidal_move():
    """A 0.3 m move at 4 m/s^2 (speed limit 1 m/s): the observation's TCP acceleration is
    -4 m/s^2 while it speeds up, 0 at cruise, +4 while it brakes; the speed peaks at the
    limit and the position ends 0.3 m from home."""
    cfg = PivotWorldConfig(sensing_delay_steps=0)
    cfg = dataclasses.replace(cfg, arm=dataclasses.replace(cfg.arm, max_linear_accel_m_s2=4.0))
    world = PivotWorld(cfg)
    obs = world.reset(seed=3, ee_angle_deg=10.0)
    assert not np.any(obs.tool_velocity_m_s) and not np.any(obs.tool_accel_m_s2)
    home = cfg.arm.home_position_m
    frames = [world.step(PivotCommand(ee_position_m=(home[0] - 0.3, home[1], home[2])))]
    frames += [world.step() for _ in range(80)]
    ax = np.array([o.tool_accel_m_s2[0] for o in frames])
    vx = np.array([o.tool_velocity_m_s[0] for o in frames])
    full = np.abs(np.abs(ax) - 4.0) < 0.04  # frames wholly inside an acceleration phase
    assert np.sum(full & (ax < 0)) >= 15 and np.sum(full & (ax > 0)) >= 15
    assert np.all(np.abs(ax) <= 4.0 + 1e-6)
    assert vx.min() == pytest.approx(-cfg.arm.max_linear_speed_m_s, abs=1e-6)
    assert frames[-1].tool_position_m[0] == pytest.approx(-0.3, abs=1e-6)
    assert not np.any(frames[-1].tool_velocity_m_s) and not np.any(frames[-1].tool_accel_m_s2)
    # the acceleration is the velocity's change over the frame
    np.testing.assert_allclose(ax[1:], np.diff(vx) / 0.01, atol=1e-9)


class _Recorded(ReactiveClose):
    """The reactive controller, with the grip it commands (the last command) per frame."""

    def reset(self, *args, **kwargs):
        super().reset(*args, **kwargs)
        self.grip = -1

    def step(self, obs):
        action = super().step(obs)
        if action.command is not None:
            self.grip = int(action.command)
        return action


def _transport_trial(gate: bool, spec: TrialSpec):
    """One transport trial of the reactive controller, with or without the arm-motion hold;
    returns the result and, per frame, (|reported TCP accel|, commanded grip; -1: none yet)."""
    world_cfg = PivotWorldConfig()
    # the reactive controller makes no corrections, so a drop-guard re-close ends its trial:
    # a guard that re-closes only on a fast slide in every frame of three and at 4 mm keeps
    # this test about the arm-motion hold (the default guard catches the heavy bar's 3 mm
    # slide after the arm stopped, and only a corrective controller turns it on from there)
    guard = DropGuardConfig(min_frames_over=3, max_slide_mm=4.0)
    controller = _Recorded(
        PivotProtocol(arm_motion=ArmMotionConfig(enabled=gate), drop_guard=guard)
    )
    frames = []

    def on_frame(obs, truth, diag):
        frames.append((float(np.linalg.norm(obs.tool_accel_m_s2)), controller.grip))

    result = run_episode(
        trial_world(world_cfg, spec), controller, spec, EndRules(rest_s=1.0), on_frame=on_frame
    )
    return result, frames


# Two carried objects of the development draw (unseen seed 10000) with the trial draws of
# transport seed 1 (keys 20 and 37): the opening search overlaps the arm's acceleration.
_CASES = [
    (
        8,
        1183191968,
        0.014974685762315445,
        2,
        9.384932849819352,
        2.720005452399695,
        0.447111333877915,
    ),
    (
        39,
        956477173,
        0.011657617116240231,
        2,
        8.136725915753123,
        4.038544145843018,
        0.36433303890184454,
    ),
]


@pytest.mark.parametrize("case", _CASES, ids=["light_0.19kg", "heavy_0.46kg"])
def test_holding_the_grip_while_the_arm_accelerates_saves_the_transport(case):
    """Loosening while the arm speeds up lets the carried bar slide (the drop guard closes
    it low, or it is dropped); holding the grip until the arm is steady and searching then
    turns it to horizontal, and no loosening command goes out while the arm accelerates."""
    index, seed, latency, delay, start, accel, distance = case
    obj = evaluation_objects(40, 10000)[index]
    spec = TrialSpec(
        seed=seed, object=obj, object_set="transport", target_deg=90.0, open_force_n=None,
        command_latency_s=latency, sensing_delay_steps=delay, initial_deg=start,
        arm_accel_m_s2=accel, move_distance_m=distance,
    )  # fmt: skip
    held, frames = _transport_trial(True, spec)
    loose, _ = _transport_trial(False, spec)
    assert not held.dropped and abs(held.error_deg) <= 10.0
    assert loose.dropped or loose.final_deg < 60.0
    # while the arm reports acceleration (after the first frames it takes the reading to
    # arrive), the grip command never loosens
    accelerating = [k for k, (a, _) in enumerate(frames) if a > 0.5]
    assert accelerating
    for k in accelerating[3:]:
        before, now = frames[k - 1][1], frames[k][1]
        if before >= 0:
            assert now >= before


def test_a_still_arm_leaves_the_protocol_unchanged():
    """The unseen benchmark's arm does not move: the world reports zero acceleration and
    the trial is the same, frame by frame, with the arm-motion hold on or off."""
    obj = evaluation_objects(40, 20000)[3]
    spec = TrialSpec(
        seed=11, object=obj, object_set="unseen", target_deg=70.0, open_force_n=None,
        command_latency_s=0.02, sensing_delay_steps=2, initial_deg=10.3,
    )  # fmt: skip
    on, frames_on = _transport_trial(True, spec)
    off, frames_off = _transport_trial(False, spec)
    assert all(a == 0.0 for a, _ in frames_on)
    assert frames_on == frames_off
    assert on.record() == off.record()


def test_the_transport_carries_the_holdable_unseen_draw():
    unseen = _Unseen(objects=12, seed=30000)
    carried = carried_objects(PivotWorldConfig(), unseen)
    drawn = {o.name for o in evaluation_objects(12, 30000)}
    assert 0 < len(carried) <= 12 and {o.name for o in carried} <= drawn


def test_evaluate_transport_flags_choose_the_carried_objects(tmp_path):
    import slipkit.pivot.experiments.tasks  # noqa: F401  (registers the pivot tasks)
    from slipkit.core.registry import build_config, get_task

    spec = get_task("evaluate", "transport")
    cfg = build_config(spec, overrides={"unseen_objects": 6})
    default_seed = _Unseen().seed
    assert {o.name for o in cfg.carried()} <= {o.name for o in evaluation_objects(6, default_seed)}
    f = tmp_path / "mine.yaml"
    f.write_text("objects:\n  - name: rod\n    mass_kg: 0.3\n")
    mine = build_config(spec, overrides={"objects": str(f)})
    assert [o.name for o in mine.carried()] == ["rod"]
    with pytest.raises(ConfigError, match="unseen.objects"):
        build_config(spec, overrides={"unseen_objects": 0})


def test_the_transport_summary_leaves_out_what_the_closed_grip_cannot_hold(tmp_path):
    # a finished run (every row logged, so no trial runs): the row of an object the closed
    # gripper cannot hold at 90 deg is reported apart; the others count, scored both where
    # slip control ended and after the wrist recovery
    from slipkit.pivot.experiments.evaluation import PivotEvalConfig, evaluate_transport
    from slipkit.pivot.objects import bundled_sets

    rows = [
        {"key": "0", "dropped": False, "error_deg": 2.0, "final_deg": 92.0, "success": True,
         "feasible": True, "slip_final_deg": 99.0, "wrist_turns": 1},
        {"key": "1", "dropped": False, "error_deg": -4.0, "final_deg": 86.0, "success": True,
         "feasible": True, "slip_final_deg": 86.0, "wrist_turns": 0},
        {"key": "2", "dropped": False, "error_deg": 28.0, "final_deg": 118.0, "success": False,
         "feasible": False, "slip_final_deg": 108.0, "wrist_turns": 2},
    ]  # fmt: skip
    (tmp_path / "transport_trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    cfg = dataclasses.replace(TransportConfig(), trials=3, success_tol_deg=5.0)
    objects = bundled_sets()[0].objects
    s = evaluate_transport(
        PivotWorldConfig(), cfg, PivotEvalConfig(), "unused.onnx", None, objects, tmp_path,
        progress=lambda _: None,
    )  # fmt: skip
    assert (s.trials, s.infeasible, s.drops) == (2, 1, 0)
    assert s.success_rate == 1.0 and s.slip_success_rate == 0.5 and s.wrist_share == 0.5
    assert s.median_abs_error_deg == pytest.approx(3.0)


def test_a_transport_of_only_unholdable_objects_says_so(tmp_path):
    from slipkit.pivot.experiments.evaluation import PivotEvalConfig, evaluate_transport
    from slipkit.pivot.objects import bundled_sets

    row = {"key": "0", "dropped": True, "error_deg": 90.0, "final_deg": 180.0,
           "success": False, "feasible": False}  # fmt: skip
    (tmp_path / "transport_trials.jsonl").write_text(json.dumps(row) + "\n")
    said = []
    s = evaluate_transport(
        PivotWorldConfig(), dataclasses.replace(TransportConfig(), trials=1), PivotEvalConfig(),
        "unused.onnx", None, bundled_sets()[0].objects, tmp_path, progress=said.append,
    )  # fmt: skip
    assert (s.trials, s.infeasible, s.drops) == (0, 1, 0) and math.isnan(s.success_rate)
    assert "no trial counts" in said[-1] and "nan" not in said[-1]
    doc = json.loads((tmp_path / "transport_summary.json").read_text())
    assert doc["success_rate"] is None  # valid JSON: null, not NaN
