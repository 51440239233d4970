"""The pivot object distribution (its sampler, seed policy and CLI) and the feasibility law
checked against direct simulations of a fully closed hold."""

import dataclasses

import numpy as np
import pytest

from slipkit.cli import main
from slipkit.core.config import ConfigError
from slipkit.pivot.distribution import (
    DEFAULT_DISTRIBUTION,
    TRAINING_SEED_LIMIT,
    PivotObjectDistribution,
    evaluation_objects,
    sample,
    training_objects,
)
from slipkit.pivot.feasibility import holdable, normal_force_at_closing, slip_onset_force_n
from slipkit.pivot.interface import CLOSING_MAX
from slipkit.pivot.objects import ObjectSpec, load_object_set
from slipkit.pivot.world import PivotWorld, PivotWorldConfig


def test_samples_are_valid_objects_inside_the_documented_ranges():
    d = DEFAULT_DISTRIBUTION
    objs = sample(300, 7)
    assert len({o.name for o in objs}) == 300
    for o in objs:
        assert isinstance(o, ObjectSpec)
        assert dataclasses.replace(o) == o  # __post_init__ accepts it again
        assert d.mass_kg[0] <= o.mass_kg <= d.mass_kg[1]
        assert d.length_mm[0] <= o.length_mm <= d.length_mm[1]
        assert d.thickness_mm[0] <= o.thickness_mm <= d.thickness_mm[1]
        assert d.friction[0] <= o.friction <= d.friction[1]
        assert o.grasp_offset_mm <= o.length_mm / 2 - 10.0
        lo, hi = d.grasp_offset_fraction
        frac = o.grasp_offset_mm / (o.length_mm / 2 - 10.0)
        assert lo - 0.01 <= frac <= hi + 0.01
        if o.shape == "cylinder":
            assert o.width_mm == o.thickness_mm
        else:
            assert d.width_mm[0] <= o.width_mm <= d.width_mm[1]
    share = np.mean([o.shape == "cylinder" for o in objs])
    assert abs(share - d.cylinder_fraction) < 0.08  # binomial sd 0.026 at n = 300
    masses = np.array([o.mass_kg for o in objs])
    assert masses.min() < 0.08 and masses.max() > 0.47  # the whole range is drawn


def test_draws_are_reproducible_prefix_stable_and_disjoint_across_seeds():
    assert sample(20, 3) == sample(20, 3)
    assert sample(5, 3) == sample(20, 3)[:5]
    a, b = sample(50, 3), sample(50, 4)
    strip = lambda o: dataclasses.replace(o, name="x")  # noqa: E731
    assert not {strip(o) for o in a} & {strip(o) for o in b}
    assert not {o.name for o in a} & {o.name for o in b}
    assert a[0].name.startswith("s3_000_")


def test_seed_policy_keeps_training_and_evaluation_draws_apart():
    assert training_objects(3, TRAINING_SEED_LIMIT - 1) == sample(3, TRAINING_SEED_LIMIT - 1)
    assert evaluation_objects(3, TRAINING_SEED_LIMIT) == sample(3, TRAINING_SEED_LIMIT)
    with pytest.raises(ConfigError, match="training objects"):
        training_objects(3, TRAINING_SEED_LIMIT)
    with pytest.raises(ConfigError, match="evaluation objects"):
        evaluation_objects(3, 0)
    with pytest.raises(ConfigError, match=r"mass_kg .* low <= high"):
        PivotObjectDistribution(mass_kg=(0.5, 0.1))
    with pytest.raises(ConfigError, match=r"friction.*\[0.05, 2\]"):
        PivotObjectDistribution(friction=(0.01, 1.0))


def test_objects_sample_cli_writes_a_file_that_loads_back_equal(tmp_path, capsys):
    out = tmp_path / "objs.yaml"
    assert main(["objects", "sample", "--n", "12", "--seed", "10001", "--out", str(out)]) == 0
    assert tuple(load_object_set(out)) == sample(12, 10001)
    assert main(["objects", "sample", "--n", "0", "--seed", "1"]) == 2
    assert "--n" in capsys.readouterr().err


def _simulated_hold(world: PivotWorld, obj: ObjectSpec, target_deg: float):
    """Fully closed at the target for 2 s: (held within 2 deg, mean normal force per pad)."""
    world.reset(seed=0, ee_angle_deg=target_deg, grip_position=CLOSING_MAX, object=obj)
    forces = []
    for _ in range(200):
        world.step()
        truth = world.ground_truth()
        forces.append(float(truth.normal_force_n.mean()))
        if truth.dropped:
            return False, float(np.mean(forces))
    return abs(truth.angle_deg - target_deg) < 2.0, float(np.mean(forces))


def test_the_friction_law_predicts_which_objects_the_closed_gripper_holds():
    """Seeded objects at random targets in 20-170 deg, away from the law's boundary
    (|margin| > 20%): the law's verdict is the simulation's."""
    cfg = PivotWorldConfig()
    rng = np.random.default_rng(0)
    verdicts = [(o, t, holdable(o, cfg, t)) for o in sample(300, 1) for t in [rng.uniform(20, 170)]]
    held = [v for v in verdicts if v[2].margin > 0.2][:4]
    slips = [v for v in verdicts if v[2].margin < -0.2][:4]
    assert len(held) == 4 and len(slips) == 4
    world = PivotWorld(cfg)
    for obj, target, f in held + slips:
        ok, force = _simulated_hold(world, obj, target)
        assert ok == f.holdable, (obj.name, target, f)
        # the law's full-closure force: servo stiffness x thickness (contact softness aside)
        assert force == pytest.approx(f.normal_force_n, rel=0.08)


def test_feasibility_law_is_consistent():
    cfg = PivotWorldConfig()
    obj = ObjectSpec()
    f90 = holdable(obj, cfg, 90.0)
    # at the rest angle the law is on its boundary
    edge = holdable(obj, cfg, 60.0, normal_force_n=slip_onset_force_n(obj, cfg, 60.0))
    assert edge.utilisation == pytest.approx(1.0, abs=1e-6)
    assert f90.holdable and f90.rest_angle_deg == 90.0
    assert normal_force_at_closing(obj, cfg, CLOSING_MAX) == pytest.approx(2000.0 * 0.016)
    assert normal_force_at_closing(obj, cfg, 0) == 0.0
    # an opening below the onset force at 10 deg turns the bar; the onset rises with the angle
    assert slip_onset_force_n(obj, cfg, 10.0) < slip_onset_force_n(obj, cfg, 45.0)
    assert slip_onset_force_n(obj, cfg, 0.0) == pytest.approx(
        obj.mass_kg * 9.81 / (2 * obj.friction), rel=1e-6
    )
    with pytest.raises(ConfigError, match="target_deg"):
        holdable(obj, cfg, 200.0)
