"""The pivot world against the friction laws (issue 11): each law, seeded, with its tolerance.

Smaller sweeps than ``slipkit evaluate --task physics`` (which runs the full grid)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from slipkit.pivot.experiments import physics as P
from slipkit.pivot.world import PadConfig, PivotWorldConfig

CFG = P.PivotPhysicsConfig()


def _check(name: str, **sweep):
    check = P.CHECKS[name](dataclasses.replace(CFG, **sweep), progress=lambda _m: None)
    assert check.measurements, name
    return check


def test_linear_slip_onset_is_coulomb():
    check = _check("coulomb_onset", frictions=(0.8,), grip_forces_n=(2.0, 6.0))
    assert check.passed
    for m in check.measurements:  # the load at onset is 2 mu N within 10%
        assert abs(m.measured / m.predicted - 1.0) <= 0.10


def test_torque_capacity_follows_the_elliptic_limit_surface():
    check = _check("limit_surface", grip_forces_n=(4.0,), tangential_shares=(0.0, 0.7))
    assert check.passed
    pure, loaded = check.measurements
    # the held tangential load takes torque capacity away: sqrt(1 - 0.7^2) = 0.71
    assert loaded.measured / pure.measured == pytest.approx(math.sqrt(1 - 0.49), rel=0.08)


def test_hertzian_patch_torque_grows_as_n_to_four_thirds():
    check = _check("limit_surface", grip_forces_n=(2.0, 8.0), tangential_shares=(0.0,))
    low, high = check.measurements
    ratio_n = high.conditions["N_per_pad"] / low.conditions["N_per_pad"]
    assert high.measured / low.measured == pytest.approx(ratio_n ** (4 / 3), rel=0.08)


def test_rest_angles_match_the_limit_surface_over_force_mass_offset():
    check = _check(
        "rest_angle", grip_forces_n=(2.0, 6.0), masses_kg=(0.15, 0.3), offsets_mm=(30.0, 70.0)
    )
    assert check.passed, [m for m in check.measurements if not m.passed]
    assert max(abs(m.error) for m in check.measurements) <= 2.0


def test_no_creep_below_the_limit():
    check = _check("creep", grip_forces_n=(4.0,))
    assert check.passed
    turn = next(m for m in check.measurements if m.conditions["what"].startswith("turn"))
    assert turn.measured <= 0.02  # deg/s at 90% of the limit


def test_constant_torque_gives_the_coulomb_viscous_speed_and_none_below_the_limit():
    check = _check("dissipation")
    assert check.passed
    below = [m for m in check.measurements if m.conditions["torque/limit"] < 1.0]
    assert all(abs(m.measured) <= 0.05 for m in below)


def test_reclose_stops_the_bar_where_the_one_dof_model_says():
    check = _check("reclose", finger_speeds_mm_s=(20.0, 150.0), latencies_s=(0.0,))
    assert check.passed
    slow, fast = check.measurements
    assert slow.measured > fast.measured  # slower fingers let it turn further


def test_halving_the_step_changes_nothing_that_matters():
    check = _check("timestep", grip_forces_n=(4.0,), timestep_divisors=(1, 2))
    assert check.passed
    for m in check.measurements:
        if "angle" in m.conditions["what"]:
            assert abs(m.error) <= 1.5


def test_reference_model_holds_inside_and_turns_outside_the_limit():
    cfg = PivotWorldConfig()
    obj = cfg.object
    ref = P.ReferencePivot(cfg, obj, dt=2e-4)
    n = 4.0
    rest = P.rest_angle_deg(cfg, obj, n)
    held, _ = ref.run(rest - 1.0, 0.0, lambda t: n, 0.2)
    assert held == pytest.approx(rest - 1.0, abs=1e-9)
    final, _ = ref.run(rest + 1.0, 0.0, lambda t: n, 6.0)
    # it turns down and comes to rest past 90 deg where gravity's torque falls to the limit
    assert final == pytest.approx(180.0 - rest, abs=1.5)


def test_patch_law_and_its_validation():
    pad = PadConfig()
    assert pad.patch_radius_m(pad.patch_ref_force_n) == pytest.approx(pad.patch_radius_mm * 1e-3)
    assert pad.patch_radius_m(8 * pad.patch_ref_force_n) == pytest.approx(
        2 * pad.patch_radius_mm * 1e-3
    )
    with pytest.raises(Exception, match="patch_exponent"):
        PadConfig(patch_exponent=2.0)
