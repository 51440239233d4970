"""The pivot world's interface: shapes, determinism, bad input."""

import dataclasses

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.pivot.interface import FEATURE_NAMES, PivotCommand
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.sensors.tactile import TaxelArrayConfig
from slipkit.pivot.world import PivotWorld, PivotWorldConfig, RandomizationConfig


def _episode(world, seed, steps=60):
    obs = [world.reset(seed=seed, ee_angle_deg=10.0)]
    obs.append(world.step(PivotCommand(grip_position=world.closing_for_force(1.5))))
    for _ in range(steps):
        obs.append(world.step())
    return np.stack([o.paper_inputs() for o in obs]), world.ground_truth()


def test_observation_is_the_papers_input_vector():
    world = PivotWorld()
    obs = world.reset(seed=0)
    x = obs.paper_inputs()
    assert x.shape == (60,) and x.dtype == np.float32 and len(FEATURE_NAMES) == 60
    assert obs.taxels_kpa.shape == (2, 7, 4)
    assert obs.dynamic.shape == (2,)
    assert obs.accelerometer_m_s2.shape == (3,)
    assert np.all(np.isfinite(x))
    assert x[58] == pytest.approx(0.0) and 0.0 < x[59] <= 255.0
    # a 25 N hold over a 12 x 35 mm stripe: pressures of tens of kPa that sum to the force
    area = 25e-6
    force = obs.taxels_kpa.sum(axis=(1, 2)) * 1e3 * area
    assert np.allclose(force, 25.0, rtol=0.15)


def test_same_seed_is_bit_identical_other_seed_differs():
    cfg = PivotWorldConfig(randomization=RandomizationConfig(mass_rel=0.2, friction_rel=0.1))
    a, ta = _episode(PivotWorld(cfg), seed=7)
    b, tb = _episode(PivotWorld(cfg), seed=7)
    c, tc = _episode(PivotWorld(cfg), seed=8)
    assert np.array_equal(a, b) and ta.angle_deg == tb.angle_deg
    assert not np.array_equal(a, c)
    assert ta.angle_deg != tc.angle_deg


def test_dead_taxels_read_zero_and_gains_spread():
    cfg = PivotWorldConfig(tactile=TaxelArrayConfig(dead_taxel_fraction=0.25, gain_spread=0.1))
    world = PivotWorld(cfg)
    world.reset(seed=3)
    gains = np.concatenate([t.gains for t in world._ep.taxels])
    assert (gains == 0).sum() == 2 * 7  # 25 % of 28 per pad
    live = gains[gains > 0]
    assert 0.05 < live.std() < 0.2


def test_objects_can_be_swapped_per_episode():
    world = PivotWorld()
    heavy = ObjectSpec(name="heavy", mass_kg=0.3, length_mm=240.0, grasp_offset_mm=60.0)
    world.reset(seed=0, object=heavy)
    assert world.object.mass_kg == 0.3
    assert world.model.body("object").mass[0] == pytest.approx(0.3)


def test_cylinder_objects_build_and_hold():
    world = PivotWorld(PivotWorldConfig(object=ObjectSpec(shape="cylinder", thickness_mm=14.0)))
    world.reset(seed=0, ee_angle_deg=45.0)
    for _ in range(50):
        world.step()
    truth = world.ground_truth()
    assert abs(truth.angle_deg - 45.0) < 1.0 and not truth.dropped


@pytest.mark.parametrize(
    "change, field",
    [
        (dict(object=ObjectSpec(mass_kg=0.2, friction=1.2)), None),
    ],
)
def test_valid_config_is_accepted(change, field):
    dataclasses.replace(PivotWorldConfig(), **change)


@pytest.mark.parametrize(
    "build, words",
    [
        (lambda: ObjectSpec(mass_kg=5.0), ["mass_kg", "[0.01, 2]"]),
        (lambda: ObjectSpec(grasp_offset_mm=95.0), ["grasp_offset_mm", "[0, 90]"]),
        (lambda: ObjectSpec(shape="banana"), ["shape", "'box'"]),
        (lambda: TaxelArrayConfig(noise_kpa=-1.0), ["noise_kpa", "[0, 100]"]),
        (lambda: PivotCommand(grip_position=300), ["grip_position", "[0, 255]"]),
        (lambda: PivotCommand(ee_angle_deg=float("nan")), ["ee_angle_deg"]),
    ],
)
def test_bad_values_are_refused_with_field_and_range(build, words):
    with pytest.raises(ConfigError) as err:
        build()
    for w in words:
        assert w in str(err.value)


def test_bad_physics_timestep_is_refused():
    from slipkit.pivot.world import PhysicsConfig

    with pytest.raises(ConfigError, match="timestep_s"):
        PhysicsConfig(timestep_s=0.003)


def test_reset_refuses_unknown_conditions():
    with pytest.raises(ConfigError, match="unknown condition 'speed'"):
        PivotWorld().reset(seed=0, speed=3)


def test_model_compiles_once_per_object_and_a_reused_model_starts_afresh():
    world = PivotWorld()
    first = world.reset(seed=2, ee_angle_deg=10.0)
    model = world.model
    for _ in range(30):
        world.step(PivotCommand(grip_position=world.closing_for_force(1.5)))
    again = world.reset(seed=2, ee_angle_deg=10.0)
    assert world.model is model  # same object: the data is reset, nothing recompiled
    assert np.array_equal(first.paper_inputs(), again.paper_inputs())
    fresh = PivotWorld().reset(seed=2, ee_angle_deg=10.0)
    assert np.array_equal(fresh.paper_inputs(), again.paper_inputs())
    heavy = ObjectSpec(name="heavy", mass_kg=0.3, length_mm=240.0, grasp_offset_mm=60.0)
    world.reset(seed=2, object=heavy)
    assert world.model is not model
    assert world.model.body("object").mass[0] == pytest.approx(0.3)


def test_drop_timer_says_dropped_once_the_bar_leaves_the_pads():
    world = PivotWorld()
    world.reset(seed=0, ee_angle_deg=10.0)
    for _ in range(10):
        world.step()
    assert not world.ground_truth().dropped  # held at 25 N
    t_open = world.ground_truth().time_s
    world.step(PivotCommand(grip_position=0, grip_speed=255))
    for _ in range(30):  # fully open: the pads lose the bar within 0.3 s
        world.step()
    truth = world.ground_truth()
    assert truth.dropped and world.drop.dropped
    assert truth.normal_force_n.max() == 0.0 and truth.time_s - t_open < 0.35
    world.step(PivotCommand(grip_position=255))
    assert world.ground_truth().dropped  # once dropped, always dropped
    world.reset(seed=0, ee_angle_deg=10.0)
    assert not world.ground_truth().dropped  # until the next episode


def test_both_pads_read_in_one_pass_give_each_pads_own_reading():
    """The world reads both pads at once (TaxelArrays) with one block of noise draws: the
    numbers must be those of reading each pad's array in turn with its own draws."""
    from slipkit.pivot.sensors.tactile import TaxelArray, TaxelArrays

    cfg = TaxelArrayConfig(dead_taxel_fraction=0.1, quantization_kpa=0.5)
    rng = np.random.default_rng(7)
    along = rng.uniform(-17.4, 17.4, 448)
    across = rng.uniform(-9.9, 9.9, 448)
    arrays = [TaxelArray(cfg, along, across, rng), TaxelArray(cfg, along, across, rng)]
    depth = rng.uniform(0.0, 1e-3, (2, 448)) * (rng.random((2, 448)) < 0.4)
    depth[1, :] = 0.0  # a pad without contact reads zero before its noise
    forces = [3.2, 0.0]
    one = [np.random.default_rng(11), np.random.default_rng(11)]
    pads = zip(arrays, depth, forces, strict=True)
    each = [a.read(a.ideal_image(d, f), one[0]) for a, d, f in pads]
    both = TaxelArrays(arrays)
    block = one[1].standard_normal(2 * 28)
    together = both.read(both.ideal_images(depth, forces), block)
    assert np.array_equal(together, np.stack(each))  # bit for bit
    assert together[0].sum() > 10.0 and together[1].max() <= cfg.noise_kpa * 5
    assert (together.reshape(2, -1)[both.gains.reshape(2, -1) == 0.0] == 0.0).all()
