"""The reduced deformable model (slipkit.hand.deformable) against the flex reference, and the
hand's response to deformable objects.

The flex curves are the stored reference table (src/slipkit/hand/flex_reference_curves.json,
re-measured by benchmarks/bench_flex_reference.py and reproduced in
tests/test_flex_reference.py); the reduced model is squeezed in the same harness with the
same integrator and pads, so the comparison is like for like.
"""

from __future__ import annotations

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.hand.deformable import MINUS_BIT, PLUS_BIT, reduced_object_geoms
from slipkit.hand.flex_reference import HAND_CONTACT, load_reference_curves, squeeze_curve
from slipkit.hand.objects import HandObjectSpec

SIZES = {
    "cylinder": ([0.025, 0.05], 25.0, 50.0),
    "sphere": ([0.028], 28.0, 56.0),
    "box": ([0.02, 0.032, 0.04], 32.0, 64.0),
}


def _reduced_curve(shape: str, e_pa: float, forces) -> dict:
    size, half_mm, along_mm = SIZES[shape]
    body = (
        '<body name="object">'
        + reduced_object_geoms(
            shape, size, half_mm * 1e-3, e_pa, 0.1, HAND_CONTACT, 'contype="0" conaffinity="0"'
        )
        + "</body>"
    )
    return squeeze_curve(
        body,
        forces,
        size_along_y_mm=along_mm,
        pad_plus_attrs=f'contype="{PLUS_BIT}" conaffinity="0"',
        pad_minus_attrs=f'contype="{MINUS_BIT}" conaffinity="0"',
    )


def _flex_reference(shape: str, e_pa: float, forces) -> np.ndarray:
    """Geometric mean of the 2- and 3-cell flex meshes (they differ by up to 60%)."""
    table = load_reference_curves()
    out = []
    for key in ("curves", "refined_cellcount3"):
        c = next(c for c in table[key] if c["shape"] == shape and c["youngs_modulus_pa"] == e_pa)
        out.append(np.interp(forces, c["force_n"], c["compression_mm"]))
    return np.sqrt(out[0] * out[1])


@pytest.mark.parametrize("shape", ["cylinder", "sphere", "box"])
def test_reduced_model_force_compression_matches_flex(shape):
    forces = (2.0, 5.0, 10.0)
    for e_pa in (3e4, 3e5, 1e6):
        reduced = np.asarray(_reduced_curve(shape, e_pa, forces)["compression_mm"])
        flex = _flex_reference(shape, e_pa, forces)
        ratio = reduced / flex
        # within 20% at 5-10 N, where the law was fitted (measured: 0-10%); the two flex meshes
        # differ by up to 60%, so a tighter bound would test the mesh, not the model; at 2 N
        # the flex sphere is softer (Hertz: stiffness grows with force), measured up to 28%
        assert np.all(np.abs(ratio[1:] - 1.0) < 0.2), (shape, e_pa, ratio)
        assert np.all(np.abs(ratio[0] - 1.0) < 0.45), (shape, e_pa, ratio)
        assert np.all(np.diff(reduced) > 0.0)


def test_hand_object_spec_deformable_fields():
    soft = HandObjectSpec(shape="sphere", youngs_modulus_kpa=100)
    assert soft.deformable and 1.0 < soft.squeeze_stiffness_n_mm < 1.6
    assert not HandObjectSpec().deformable and HandObjectSpec().squeeze_stiffness_n_mm == np.inf
    with pytest.raises(ConfigError, match="youngs_modulus_kpa"):
        HandObjectSpec(shape="brick", youngs_modulus_kpa=50)
    with pytest.raises(ConfigError, match="youngs_modulus_kpa"):
        HandObjectSpec(youngs_modulus_kpa=-1)


def _squeeze_in_hand(obj: HandObjectSpec, motor_rad: float = 1.5, steps: int = 250):
    from slipkit.hand.interface import HandCommand
    from slipkit.hand.world import HandWorld

    world = HandWorld()
    obs = world.reset(seed=0, object=obj)
    for t in range(steps):
        m = min(motor_rad, 0.01 * t)
        obs = world.step(HandCommand(motor_position_rad=(m, 0.0, m)))
    return obs, world.ground_truth()


def test_hand_sensors_respond_to_deformable_objects_and_spread_over_the_patch():
    rigid = HandObjectSpec(shape="cylinder", diameter_mm=50)
    soft = rigid.with_(youngs_modulus_kpa=50)
    obs_r, truth_r = _squeeze_in_hand(rigid)
    obs_s, truth_s = _squeeze_in_hand(soft)
    # the sensors see the soft object: proximal pressure on both grasping fingers
    assert obs_s.pressure[[0, 2], :5].max(axis=1).min() >= 5
    # the soft cylinder is compressed by millimetres, the rigid one not at all
    assert truth_r.compression_mm.sum() == 0.0
    assert truth_s.compression_mm.sum() > 2.0
    # compression = squeeze force / stiffness (the grip force is what the fingers press)
    k = soft.squeeze_stiffness_n_mm
    grip = truth_s.grip_force_n[[0, 2]].mean()
    assert truth_s.compression_mm.sum() == pytest.approx(grip / k, rel=0.3)

    # the pressed-flat patch spreads the load over more sensors than the rigid contact
    def spread(p):
        p = p[:5].astype(float)
        return (p > 0.2 * p.max()).sum()

    assert spread(obs_s.pressure[0]) > spread(obs_r.pressure[0])
    # the proximal encoders close further on the soft object
    assert (obs_s.proximal_angle_rad - obs_r.proximal_angle_rad)[[0, 2]].min() > 0.02
