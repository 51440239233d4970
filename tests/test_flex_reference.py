"""Flex reference objects and the squeeze harness (slipkit.hand.flex_reference).

MuJoCo is deterministic on one thread, so the numbers below are reproducible; the
bounds are physical facts with margins, not snapshots (except the check that the stored
reference table is reproduced).
"""

from __future__ import annotations

import numpy as np
import pytest

from slipkit.core.config import ConfigError
from slipkit.hand.flex_reference import (
    FlexObjectSpec,
    flex_contact_forces,
    flex_object_xml,
    load_reference_curves,
    object_size_along_y_mm,
    rigid_object_xml,
    squeeze_curve,
)

SIZES = {
    "cylinder": dict(diameter_mm=50.0, length_mm=100.0),
    "sphere": dict(diameter_mm=56.0),
    "box": dict(width_mm=40.0, height_mm=64.0, length_mm=80.0),
}
FORCES = (1.0, 2.0, 5.0, 10.0, 20.0)


def _curve(shape: str, e: float, forces=FORCES, **kw) -> dict:
    spec = FlexObjectSpec(shape=shape, youngs_modulus_pa=e, **SIZES[shape])
    return squeeze_curve(spec.xml(), forces, size_along_y_mm=spec.size_along_y_mm, **kw)


@pytest.fixture(scope="module")
def cylinder_soft() -> dict:
    return _curve("cylinder", 3e4, keep_model=True)


@pytest.fixture(scope="module")
def cylinder_stiff() -> dict:
    return _curve("cylinder", 1e6)


def test_spec_validates_and_names_the_field():
    with pytest.raises(ConfigError, match="youngs_modulus_pa"):
        FlexObjectSpec(youngs_modulus_pa=-1.0)
    with pytest.raises(ConfigError, match="shape"):
        flex_object_xml("torus")
    with pytest.raises(ConfigError, match="poisson"):
        FlexObjectSpec(poisson=0.5)
    xml = flex_object_xml("box", width_mm=40, height_mm=64, length_mm=80, youngs_modulus_pa=2e5)
    assert 'type="box"' in xml and 'young="200000"' in xml and 'dof="trilinear"' in xml
    assert object_size_along_y_mm("box", height_mm=64) == 64.0


def test_collision_surface_has_the_nominal_size():
    import mujoco

    for shape, size in SIZES.items():
        spec = FlexObjectSpec(shape=shape, **size)
        m = mujoco.MjModel.from_xml_string(
            f'<mujoco><option integrator="discrete"/><worldbody>{spec.xml()}</worldbody></mujoco>'
        )
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        span = d.flexvert_xpos.max(0) - d.flexvert_xpos.min(0) + 2 * m.flex_radius[0]
        np.testing.assert_allclose(span * 1e3, np.array(spec.extents_m) * 1e3, atol=0.05)


def test_compression_grows_with_force_and_falls_with_stiffness(cylinder_soft, cylinder_stiff):
    soft = np.array(cylinder_soft["compression_mm"])
    stiff = np.array(cylinder_stiff["compression_mm"])
    assert np.all(np.diff(soft) > 0) and np.all(np.diff(stiff) > 0)
    assert soft[0] > 0.0 and stiff[0] > 0.0
    # 33x stiffer material: at least 5x less compression at every force (measured 9-17x).
    assert np.all(soft > 5.0 * stiff)
    # Roughly proportional to force at small strain: 1 N -> 5 N within 25 % of 5x.
    assert 3.75 < stiff[2] / stiff[0] < 6.25
    # Measured: 1.8 / 11.1 / 19.3 mm (E = 3e4) and 0.11 / 1.0 / 1.9 mm (E = 1e6) at 1/10/20 N.
    assert 8.0 < soft[3] < 15.0 and 0.6 < stiff[3] < 1.5


def test_forces_are_the_applied_forces_and_the_object_stays_centred(cylinder_soft):
    r = cylinder_soft
    assert all(r["settled"])
    for key in ("force_plus_n", "force_minus_n", "flex_force_plus_n", "flex_force_minus_n"):
        np.testing.assert_allclose(r[key], FORCES, rtol=0.1)
    assert max(abs(x) for x in r["center_drift_mm"]) < 0.05


def test_flex_contact_forces_finds_the_flex_contacts(cylinder_soft):
    m, d, pads = cylinder_soft["model"], cylinder_soft["data"], cylinder_soft["pad_geom_ids"]
    contacts = flex_contact_forces(m, d, pads)
    assert len(contacts) >= 4
    gap_m = cylinder_soft["gap_mm"][-1] / 1e3
    for g in pads:
        mine = [c for c in contacts if c[0] == g]
        assert mine, "each pad touches the flex"
        total = sum(f for _, _, f in mine)
        assert total == pytest.approx(FORCES[-1], rel=0.1)
        for _, pos, f in mine:
            assert f >= 0.0 and pos.shape == (3,)
            assert abs(abs(pos[1]) - gap_m / 2) < 2e-3  # on the pad face
    # flex side of these contacts: geom = -1 and flex set
    for i in range(d.ncon):
        c = d.contact[i]
        if c.geom[1] in pads or c.geom[0] in pads:
            assert -1 in (c.geom[0], c.geom[1]) and max(c.flex) >= 0
    assert flex_contact_forces(m, d, []) == []


@pytest.mark.parametrize("shape", ["cylinder", "sphere", "box"])
def test_no_pass_through_at_20_n_for_the_softest_material(shape):
    r = _curve(shape, 3e4, forces=(5.0, 20.0), settle_s=0.3)
    size = object_size_along_y_mm(shape, **SIZES[shape])
    assert r["gap_mm"][-1] > 0.0
    assert 0.0 < r["compression_mm"][-1] < size / 2
    assert r["force_plus_n"][-1] == pytest.approx(20.0, rel=0.1)


def test_stored_table_has_no_pass_through_and_is_monotonic():
    table = load_reference_curves()
    assert len(table["curves"]) == 12
    by = {}
    for rec in table["curves"]:
        c = np.array(rec["compression_mm"])
        assert np.all(np.diff(c) > 0)
        assert c[-1] < rec["size_along_y_mm"] / 2
        np.testing.assert_allclose(rec["measured_force_plus_n"], rec["force_n"], rtol=0.1)
        np.testing.assert_allclose(rec["flex_contact_force_n"], rec["force_n"], rtol=0.1)
        by[(rec["shape"], rec["youngs_modulus_pa"])] = c
    for shape in SIZES:
        cs = [by[(shape, e)] for e in (3e4, 1e5, 3e5, 1e6)]
        for a, b in zip(cs, cs[1:], strict=False):
            assert np.all(a > b)  # stiffer material, less compression at every force


def test_stored_table_is_reproduced():
    rec = next(
        r
        for r in load_reference_curves()["curves"]
        if r["shape"] == "box" and r["youngs_modulus_pa"] == 1e5
    )
    r = _curve("box", 1e5)
    np.testing.assert_allclose(r["compression_mm"], rec["compression_mm"], rtol=0.02, atol=0.01)


def test_rigid_baseline_is_only_the_contact_softness(cylinder_soft):
    for shape, size in SIZES.items():
        r = squeeze_curve(
            rigid_object_xml(shape, **size),
            FORCES,
            size_along_y_mm=object_size_along_y_mm(shape, **size),
        )
        c = np.array(r["compression_mm"])
        # Measured at 20 N: box 0.34, cylinder 0.63, sphere 1.0 mm (fewer contacts: softer).
        assert np.all(np.diff(c) > 0) and c[-1] < 1.2
        assert c[0] > 0.0  # soft contact: some penetration even at 1 N
        np.testing.assert_allclose(r["force_plus_n"], FORCES, rtol=0.05)
    assert c[-1] < 0.1 * cylinder_soft["compression_mm"][-1]
