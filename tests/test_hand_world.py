"""The hand world of paper 001: the underactuated finger, sensors, movement file, objects."""

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.hand.interface import HandCommand
from slipkit.hand.movement import Movement, lift_hold_carry, load_movement
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS, HandObjectSpec, load_hand_object_set
from slipkit.hand.sensors.barometer import BarometerConfig, BarometerRow, FaultConfig
from slipkit.hand.world import HandWorld

CYLINDER = DEFAULT_HAND_OBJECTS[0]


def _close_to_touch(world, obs):
    """Close fingers 0 and 2 until one of their proximal sensors exceeds 1 (the paper)."""
    pos = np.zeros(3)
    done = {0: False, 2: False}
    for _ in range(400):
        for k in done:
            if not done[k]:
                if obs.pressure[k, :5].max() > 1:
                    done[k] = True
                else:
                    pos[k] += 0.02
        obs = world.step(HandCommand(motor_position_rad=tuple(pos)))
        if all(done.values()):
            break
    return pos, obs


def _hold(world, squeeze_rad, obj=CYLINDER, roll=0.0, seconds=3.0):
    obs = world.reset(seed=1, object=obj, movement=lift_hold_carry(roll))
    pos, obs = _close_to_touch(world, obs)
    pos[[0, 2]] += squeeze_rad
    for _ in range(40):
        world.step(HandCommand(motor_position_rad=tuple(pos)))
    world.step(HandCommand(play_movement=True))
    slip = 0.0
    for _ in range(int(seconds / world.control_dt_s)):
        world.step()
        truth = world.ground_truth()
        slip = max(slip, truth.slip_mm)
        if truth.dropped:
            break
    return slip, truth


def test_observation_shapes_types_and_determinism():
    a, b, c = HandWorld(), HandWorld(), HandWorld()
    obs = [w.reset(seed=s) for w, s in ((a, 3), (b, 3), (c, 4))]
    for _ in range(30):
        cmd = HandCommand(motor_position_rad=(0.5, 0.0, 0.5))
        obs = [w.step(cmd) for w in (a, b, c)]
    assert obs[0].pressure.shape == (3, 9) and obs[0].pressure.dtype == np.int64
    assert obs[0].motor_load_n.shape == (3,) and obs[0].motor_position_rad.shape == (3,)
    assert np.array_equal(obs[0].pressure, obs[1].pressure)
    assert np.array_equal(obs[0].motor_load_n, obs[1].motor_load_n)
    assert not np.array_equal(obs[0].pressure, obs[2].pressure)  # other seed: other noise
    assert np.all(obs[0].pressure[1] == 0), "finger 1 is the broken finger"


def test_underactuated_finger_distal_curls_only_once_proximal_is_blocked():
    far = CYLINDER.with_(grasp_depth_mm=120.0, diameter_mm=20.0)  # beyond the fingers' reach
    world = HandWorld()
    world.reset(seed=0, object=far)
    for _ in range(150):
        world.step(HandCommand(motor_position_rad=(1.2, 0.0, 0.0)))
    q = world.data.qpos
    prox, dist = q[world.model.joint("prox0").qposadr[0]], q[world.model.joint("dist0").qposadr[0]]
    free_load = world.step().motor_load_n[0]
    assert prox > 0.6 and dist < 0.1  # free: the proximal link curls, the distal stays straight
    world.reset(seed=0, object=CYLINDER)
    for _ in range(150):
        world.step(HandCommand(motor_position_rad=(2.5, 0.0, 2.5)))
    prox = world.data.qpos[world.model.joint("prox0").qposadr[0]]
    dist = world.data.qpos[world.model.joint("dist0").qposadr[0]]
    stalled_load = world.step().motor_load_n[0]
    assert prox < 0.35 and dist > 0.5  # blocked by the cylinder: the distal link wraps it
    assert stalled_load > 1.5 * free_load  # motor load: stalled on the object vs curling freely


def test_light_squeeze_lets_the_cylinder_slip_firm_squeeze_holds_it_through_the_lift():
    world = HandWorld()
    slip, truth = _hold(world, 0.05)  # fingers down: it slides ~1 cm into the fingers' cage
    assert slip > 5.0
    slip, truth = _hold(world, 0.05, roll=90.0)  # fingers horizontal: nothing cages it
    assert truth.dropped and slip > 20.0
    slip, truth = _hold(world, 0.4)
    assert not truth.dropped and slip < 1.5
    # 0.2 kg with friction 0.8 needs about 1.2 N per finger; 0.4 rad gives more than twice
    assert truth.grip_force_n[0] > 2.4 and truth.grip_force_n[2] > 2.4


def test_barometer_contact_between_two_sensors_reads_weaker_than_on_a_sensor():
    rng = np.random.default_rng(0)
    cfg = BarometerConfig(gain_spread=0.0, noise_counts=0.0)
    row = BarometerRow(cfg, FaultConfig(), np.arange(5) * 11.0 + 9, np.arange(4) * 11.0 + 6, rng)
    on = row.ideal([(0, 31.0, 0.0, 1.0)])
    between = row.ideal([(0, 36.5, 0.0, 1.0)])
    assert on.max() == pytest.approx(20.0)
    assert between.max() < 0.5 * on.max()  # 1 N midway: each neighbour sees under half
    reading = row.read(on, rng)
    assert reading.dtype == np.int64 and reading[2] == 20


def test_fault_model_unreliable_distal_and_broken_finger():
    rng = np.random.default_rng(0)
    row = BarometerRow(
        BarometerConfig(), FaultConfig(), np.arange(5) * 11.0 + 9, np.arange(4) * 11.0 + 6, rng
    )
    quiet = np.stack([row.read(np.zeros(9), rng) for _ in range(500)])
    assert quiet[:, :5].max() <= 1  # proximal: noise under one count at rest
    assert quiet[:, 5:].max() >= 5  # distal: unreliable
    broken = BarometerRow(
        BarometerConfig(),
        FaultConfig(),
        np.arange(5) * 11.0 + 9,
        np.arange(4) * 11.0 + 6,
        rng,
        broken=True,
    )
    assert broken.read(np.full(9, 50.0), rng).sum() == 0


def test_movement_file_round_trip_and_bad_files(tmp_path):
    move = lift_hold_carry(45.0)
    path = move.to_csv(tmp_path / "m.csv")
    back = load_movement(path)
    assert np.allclose(back.waypoints, move.waypoints)
    pos, roll, vel, _ = back.pose(0.6)  # half way up the lift: 40 mm, at full speed
    assert pos[2] == pytest.approx(0.04) and np.degrees(roll) == pytest.approx(45.0)
    assert vel[2] == pytest.approx(np.pi / 2 * 0.08 / 0.6)
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,x_mm,y_mm,z_mm,roll_deg\n0,0,0,0,0\n0.5,0,0,0,300\n")
    with pytest.raises(ConfigError, match="roll_deg"):
        load_movement(bad)
    with pytest.raises(ConfigError, match="increase"):
        Movement(np.array([[0, 0, 0, 0, 0], [0, 1, 0, 0, 0.0]]))


def test_hand_object_files_name_the_bad_field(tmp_path):
    good = tmp_path / "set.yaml"
    good.write_text(
        "objects:\n  - {name: a, shape: sphere, diameter_mm: 40}\n  - {name: b, shape: brick}\n"
    )
    specs = load_hand_object_set(good)
    assert [s.shape for s in specs] == ["sphere", "brick"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("shape: cone\n")
    with pytest.raises(ConfigError, match="shape"):
        load_hand_object_set(bad)
    with pytest.raises(ConfigError, match=r"mass_kg.*\[0.01, 2\]"):
        HandObjectSpec(mass_kg=5.0)


@pytest.mark.parametrize("obj", DEFAULT_HAND_OBJECTS, ids=lambda o: o.name)
def test_every_shape_steps_without_nan(obj):
    world = HandWorld()
    obs = world.reset(seed=0, object=obj, movement=lift_hold_carry(90.0))
    _, obs = _close_to_touch(world, obs)
    assert obs.pressure[[0, 2], :5].max() > 1
    for _ in range(25):
        obs = world.step(HandCommand(play_movement=True))
    assert np.all(np.isfinite(obs.motor_load_n)) and np.isfinite(world.ground_truth().slip_mm)


def test_model_compiles_once_per_object_and_a_reused_model_starts_afresh():
    world = HandWorld()
    first = world.reset(seed=5, object=CYLINDER)
    model = world.model
    for _ in range(30):
        world.step(HandCommand(motor_position_rad=(1.0, 0.0, 1.0)))
    again = world.reset(seed=5, object=CYLINDER)
    assert world.model is model  # same object: the data is reset, nothing recompiled
    assert np.array_equal(first.pressure, again.pressure)
    assert np.array_equal(first.motor_position_rad, again.motor_position_rad)
    world.reset(seed=5, object=DEFAULT_HAND_OBJECTS[1])
    assert world.model is not model


def test_drop_timer_counts_only_after_release_and_says_dropped_once_the_object_is_lost():
    world = HandWorld()
    world.reset(seed=1, object=CYLINDER, movement=lift_hold_carry(90.0), pull=True)
    for _ in range(100):  # open fingers, object pinned: no contact, yet not dropped
        world.step()
    assert world.ground_truth().grip_force_n.max() == 0.0
    assert not world.ground_truth().dropped and world.drop.without_contact_s == 0.0
    world.step(HandCommand(play_movement=True))  # released without a grasp: it falls
    for _ in range(50):
        world.step()
    truth = world.ground_truth()
    assert truth.dropped and world.drop.dropped and not truth.in_contact
    world.reset(seed=1, object=CYLINDER)
    assert not world.ground_truth().dropped
