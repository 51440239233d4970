"""Physical facts of the pivot world, with numbers (all seeded)."""

import numpy as np
import pytest

from slipkit.pivot.control.estimation import StripeTemplateMatcher, TactileAngleTracker
from slipkit.pivot.interface import PivotCommand
from slipkit.pivot.world import PivotWorld


@pytest.fixture(scope="module")
def world():
    return PivotWorld()


def _run(world, steps, command=None):
    truths = []
    obs = []
    for i in range(steps):
        obs.append(world.step(command if i == 0 else None))
        truths.append(world.ground_truth())
    return obs, truths


def test_firm_grip_holds_the_bar_horizontal_for_2s(world):
    # 90 deg is the worst case: the full gravity torque of the 0.2 kg bar, 5 cm off its COM.
    world.reset(seed=0, ee_angle_deg=90.0)
    start = world.ground_truth().angle_deg
    _, truths = _run(world, 200)
    rotation = max(abs(t.angle_deg - start) for t in truths)
    assert rotation < 0.5, f"bar turned {rotation:.3f} deg in a firm 25 N hold"
    assert not truths[-1].dropped
    assert np.all(truths[-1].normal_force_n > 20.0)


def _mean_speed_after_opening(world, force_n):
    world.reset(seed=0, ee_angle_deg=30.0)
    _, truths = _run(world, 60, PivotCommand(grip_position=world.closing_for_force(force_n)))
    angles = np.array([t.angle_deg for t in truths])
    return (angles[-1] - angles[0]) / (0.01 * (len(angles) - 1))


def test_less_grip_force_gives_faster_rotation(world):
    forces = [3.0, 2.0, 1.3]  # three opening amounts, from slight to more
    speeds = [_mean_speed_after_opening(world, f) for f in forces]
    assert speeds[0] < speeds[1] < speeds[2], f"speeds {speeds} deg/s are not monotone in force"
    assert speeds[2] > 50.0, "the widest opening should turn the bar quickly"


def test_reclosing_stops_rotation_within_100ms_and_holds(world):
    world.reset(seed=1, ee_angle_deg=30.0)
    world.step(PivotCommand(grip_position=world.closing_for_force(1.5)))
    hold = world.closing_for_force(world.config.hold_force_n)
    for _ in range(300):
        world.step()
        if world.ground_truth().angle_deg >= 60.0:
            break
    assert world.ground_truth().angle_deg >= 60.0, "the bar never turned to 60 deg"
    speed_at_command = world.ground_truth().angular_velocity_deg_s
    assert speed_at_command > 30.0
    world.step(PivotCommand(grip_position=hold))
    stop_time = None
    for k in range(1, 30):
        world.step()
        if abs(world.ground_truth().angular_velocity_deg_s) < 5.0:
            stop_time = 0.01 * (k + 1)
            break
    assert stop_time is not None and stop_time <= 0.1, f"stopped after {stop_time} s"
    rest = world.ground_truth().angle_deg
    _, truths = _run(world, 100)
    drift = max(abs(t.angle_deg - rest) for t in truths)
    assert drift < 0.5, f"drifted {drift:.2f} deg in the second after stopping"


def test_static_images_encode_the_angle_over_a_full_slip(world):
    world.reset(seed=2, ee_angle_deg=10.0)
    matcher = StripeTemplateMatcher()
    tracker = TactileAngleTracker(10.0, estimator=matcher)
    obs, truths = _run(world, 250, PivotCommand(grip_position=world.closing_for_force(1.5)))
    true = np.array([t.angle_deg for t in truths])
    assert true.max() > 175.0, "the demonstration should cover 0..180 deg"
    est = np.array([tracker.update(o.taxels_kpa, o.ee_angle_deg) for o in obs])
    err = np.abs(((est - true) + 90.0) % 180.0 - 90.0)
    assert np.median(err) < 3.0, f"median error {np.median(err):.2f} deg"
    assert np.percentile(err, 95) < 8.0, f"p95 error {np.percentile(err, 95):.2f} deg"
    # history resolves the 180-degree ambiguity: the continuous estimate tracks too
    assert abs(est[-1] - true[-1]) < 5.0


def test_dynamic_signal_is_10x_higher_in_slip_than_in_hold(world):
    world.reset(seed=3, ee_angle_deg=10.0)
    obs_hold, _ = _run(world, 100)
    hold_level = np.mean([o.dynamic.mean() for o in obs_hold])
    obs, truths = _run(world, 200, PivotCommand(grip_position=world.closing_for_force(1.5)))
    slipping = [
        o.dynamic.mean()
        for o, t in zip(obs, truths, strict=True)
        if abs(t.angular_velocity_deg_s) > 30.0
    ]
    assert len(slipping) > 20
    assert np.mean(slipping) > 10.0 * hold_level, (np.mean(slipping), hold_level)


def test_accelerometer_label_matches_true_angle_at_rest(world):
    for angle in (10.0, 60.0, 120.0, 170.0):
        world.reset(seed=4, ee_angle_deg=angle)
        _run(world, 20)
        truth = world.ground_truth()
        assert abs(truth.accel_angle_deg - truth.angle_deg) < 1.0
        assert abs(truth.angle_deg - angle) < 0.5


def test_end_effector_moves_with_finite_acceleration(world):
    world.reset(seed=5, ee_angle_deg=10.0)
    cmd = PivotCommand(ee_angle_deg=40.0, ee_position_m=(0.2, 0.0, 1.0))
    obs, truths = _run(world, 80, cmd)
    a = np.array([o.ee_angle_deg for o in obs])
    rate = np.diff(a) / 0.01
    accel = np.diff(rate) / 0.01
    cfg = world.config.arm
    assert abs(a[-1] - 40.0) < 1e-6
    assert rate.max() <= cfg.max_angular_speed_deg_s + 1e-6
    assert np.abs(accel).max() <= cfg.max_angular_accel_deg_s2 * 1.01
    # the firmly held bar turns with the end-effector
    assert abs(truths[-1].angle_deg - 40.0) < 1.0


def test_command_latency_delays_the_gripper(world):
    world.reset(seed=6, ee_angle_deg=10.0)
    closing0 = world.step().grip_closing
    obs = world.step(PivotCommand(grip_position=0))
    # the command reaches the servo 8 ms later and the reading arrives one step late
    assert abs(obs.grip_closing - closing0) < 0.5
    obs, _ = _run(world, 60)
    closing = np.array([o.grip_closing for o in obs])
    # the servo first unloads the 25 N squeeze, then the fingers open at about 150 mm/s
    # (450 counts/s) until the end stop
    speed = -np.diff(closing).min() / 0.01
    assert 300.0 < speed < 480.0, speed
    assert closing[-1] < 2.0
