"""The hand's object and disturbance distribution, the new shapes and pulls, touch fallback."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slipkit.core.config import ConfigError, from_dict, to_dict
from slipkit.core.control import Done
from slipkit.hand.control.events import Touched
from slipkit.hand.control.touch import TouchCloser, TouchConfig
from slipkit.hand.distribution import (
    EVALUATION_SEEDS,
    TRAINING_SEEDS,
    HandDistribution,
    check_seed,
    sample,
    sample_scenarios,
)
from slipkit.hand.movement import lift_shake
from slipkit.hand.objects import HandObjectSpec, HandPartSpec
from slipkit.hand.world import DisturbanceConfig, HandWorld


def test_sampling_is_seeded_and_covers_every_shape():
    a, b = sample(60, 5), sample(60, 5)
    assert a == b and a != sample(60, 6)
    shapes = {o.shape for o in a}
    assert shapes == {"cylinder", "sphere", "box", "brick", "compound", "mesh"}
    assert any(o.deformable for o in a)
    # each object has its own stream: the first 10 of 60 are the 10 of a set of 10
    assert sample(10, 5) == a[:10]
    for o in a:  # every sampled object lies clear of the palm and fits between the fingers
        lo, hi = o.bounds_mm()
        gripped = o.parts[0].half_extent_mm[1] * 2 if o.parts else hi[1] - lo[1]
        assert o.grasp_depth_mm + lo[0] >= 2.9 and gripped <= 66.0 + 1e-6


def test_training_and_evaluation_seeds_never_overlap():
    assert TRAINING_SEEDS.stop <= EVALUATION_SEEDS.start
    assert check_seed(7, "train") == 7
    with pytest.raises(ConfigError, match=r"eval_seed = 7 is out of range: evaluation seeds"):
        check_seed(7, "eval", "eval_seed")
    with pytest.raises(ConfigError, match="training seeds"):
        check_seed(EVALUATION_SEEDS.start, "train")
    train = {o for o in sample(50, 0)}
    held_out = {o for o in sample(50, EVALUATION_SEEDS.start)}
    assert not train & held_out


def test_scenarios_draw_every_pull_profile_and_motion():
    sc = sample_scenarios(80, 1)
    assert {s.motion for s in sc} == {"carry", "lift", "shake"}
    assert {s.label for s in sc} == {"gravity", "ramp", "step", "impulse", "sinusoid"}
    dirs = np.array([s.pull.pull_direction for s in sc if s.pull is not None])
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0, atol=1e-3)
    assert (dirs[:, 2] > -0.99).sum() >= 10  # not only straight down


def test_distribution_refuses_bad_ranges():
    with pytest.raises(ConfigError, match=r"distribution.mass_kg = \[0.5, 0.1\]"):
        HandDistribution(mass_kg=(0.5, 0.1))
    with pytest.raises(ConfigError, match="shapes"):
        HandDistribution(shapes=("cube",))
    with pytest.raises(ConfigError, match="neither a file nor a bundled mesh"):
        HandDistribution(mesh_files=("nothing.stl",))


def test_pull_profiles_have_their_shape():
    t = np.arange(0.0, 3.0, 0.001)
    step = DisturbanceConfig(pull_profile="step", pull_start_s=1.0, pull_max_n=4.0).force_n(t)
    assert step[999] == 0.0 and step[1000] == 4.0 and step[-1] == 4.0
    imp = DisturbanceConfig(
        pull_profile="impulse", pull_start_s=1.0, pull_max_n=5.0, pull_duration_s=0.1
    ).force_n(t)
    assert imp.max() == 5.0 and abs((imp > 0).sum() * 0.001 - 0.1) < 0.002
    sin = DisturbanceConfig(
        pull_profile="sinusoid", pull_start_s=0.0, pull_max_n=2.0, pull_frequency_hz=2.0
    ).force_n(t)
    assert abs(sin.max() - 2.0) < 1e-3 and sin.min() >= 0.0 and abs(sin[250] - 2.0) < 1e-3
    ramp = DisturbanceConfig(pull_start_s=0.0, pull_rate_n_s=4.0, pull_max_n=3.0).force_n(t)
    assert abs(ramp[500] - 2.0) < 1e-9 and ramp[-1] == 3.0


def test_a_step_pull_acts_on_the_object_at_once():
    """The world applies the profile: a 6 N step pull is at full force in the first
    control period of the movement (a ramp at 200 N/s would still be at 0.8 N)."""
    pull = DisturbanceConfig(pull_profile="step", pull_start_s=0.0, pull_max_n=6.0)
    world = HandWorld(disturbance=pull)
    obj = HandObjectSpec(shape="sphere", diameter_mm=30, mass_kg=0.1, grasp_depth_mm=40)
    world.reset(seed=0, object=obj, pull=True)
    from slipkit.hand.interface import HandCommand

    world.step(HandCommand(play_movement=True))
    assert world.ground_truth().pull_n == pytest.approx(6.0)


def test_compound_and_mesh_objects_build_and_are_gripped():
    """An L-shaped compound object and a bundled mesh are gripped and touch completes."""
    l_shape = HandObjectSpec(
        name="l",
        shape="compound",
        mass_kg=0.2,
        grasp_depth_mm=30,
        parts=(
            HandPartSpec("box", (40.0, 40.0, 50.0), (0.0, 0.0, 0.0)),
            HandPartSpec("box", (40.0, 60.0, 30.0), (0.0, -10.0, 40.0)),
        ),
    )
    egg = HandObjectSpec(name="egg", shape="mesh", mesh_file="egg.obj", grasp_depth_mm=32)
    assert l_shape.grasp_size_mm == pytest.approx(60.0)
    assert 45.0 < egg.grasp_size_mm < 53.0
    for obj in (l_shape, egg):
        world = HandWorld()
        obs = world.reset(seed=0, object=obj)
        closer = TouchCloser()
        for _ in range(300):
            action = closer.step(obs)
            obs = world.step(action.command)
            if action.has(Done):
                break
        assert action.has(Done), obj.name
        assert world.ground_truth().grip_force_n[[0, 2]].min() > 0.1
    # the new fields round-trip through an object file's mapping
    assert from_dict(HandObjectSpec, json.loads(json.dumps(to_dict(l_shape)))) == l_shape
    with pytest.raises(ConfigError, match="at least 2 parts"):
        HandObjectSpec(shape="compound", parts=l_shape.parts[:1])
    with pytest.raises(ConfigError, match="needs shape cylinder, sphere or box"):
        HandObjectSpec(shape="mesh", mesh_file="egg.obj", youngs_modulus_kpa=100)


def _close(world, obj, config):
    obs = world.reset(seed=0, object=obj)
    closer = TouchCloser(config)
    events = []
    for _ in range(300):
        action = closer.step(obs)
        events += action.events
        obs = world.step(action.command)
        if action.has(Done) or closer.diagnostics().failed:
            break
    return closer.diagnostics(), [e for e in events if isinstance(e, Touched)]


def test_touch_fallback_completes_where_no_sensor_sees_the_contact():
    """A wide box held far from the palm meets the thumb's proximal link past its last
    sensor: the paper's rule alone gives up, the load-and-encoder fallback touches."""
    box = sample(12, 3)[4]  # a brick whose far edge meets finger 2 past its last sensor
    world = HandWorld()
    paper, _ = _close(world, box, TouchConfig(fallback=False))
    assert paper.failed and 2 not in paper.touched
    both, touched = _close(world, box, TouchConfig())
    assert not both.failed and both.touched == (0, 2)
    assert dict(zip(both.touched, both.rules, strict=True))[2] == "load"
    assert {e.finger: e.rule for e in touched}[0] == "pressure"
    # on nothing at all the fallback does not fire: the fingers close to their limit
    far = HandObjectSpec(shape="sphere", diameter_mm=20, grasp_depth_mm=115)
    nothing, _ = _close(world, far, TouchConfig())
    assert nothing.failed and "load" not in nothing.rules


def test_shake_movement_turns_at_its_amplitude():
    m = lift_shake(0.0, amplitude_mm=10.0, frequency_hz=2.0)
    pos, _roll, _v, _r = m.poses(np.arange(0.0, m.duration_s, 0.01))
    assert pos[:, 1].max() == pytest.approx(0.010, abs=1e-4)
    assert pos[:, 1].min() == pytest.approx(-0.010, abs=1e-4)
    with pytest.raises(ConfigError, match="amplitude_mm"):
        lift_shake(0.0, amplitude_mm=0.0)


def test_objects_sample_cli_writes_a_readable_hand_set(tmp_path):
    out = tmp_path / "set.yaml"
    exe = Path(sys.executable).with_name("slipkit")
    cmd = [str(exe), "objects", "sample", "--robot", "hand"]
    r = subprocess.run([*cmd, "--n", "8", "--seed", "2", "--out", str(out)], capture_output=True)
    assert r.returncode == 0, r.stderr
    from slipkit.hand.objects import load_hand_object_set

    assert tuple(load_hand_object_set(out)) == sample(8, 2)
