"""The drop guard: translational slip seen by touch closes the gripper before a drop."""

import numpy as np
import pytest

from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.drop_guard import DropGuard, DropGuardConfig, footprint_radius_mm
from slipkit.pivot.control.protocol import PivotProtocol
from slipkit.pivot.experiments.episode import EndRules, TrialSpec, run_episode, trial_world
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.world import PivotWorldConfig


def test_rotation_explains_the_dynamic_reading_translation_does_not():
    cfg = DropGuardConfig(
        rotation_gain=1.0, threshold=25.0, frames=3, max_slide_mm=8.0
    )  # the slow-slide case below integrates to 8 mm
    guard = DropGuard(cfg)
    # a fast pivot: 300 deg/s of a footprint of 8 mm mean radius explains 8 * 5.24 = 42 a.u.
    assert all(guard.update(40.0, 300.0, 8.0, 0.01 * k) == "" for k in range(100))
    # the same reading with the bar (as touch sees it) at rest: a fast slide along the
    # pads, reported on the second frame over the threshold (2 of the last 3)
    guard.reset()
    fast = [bool(guard.update(30.0, 0.0, 8.0, 0.01 * k)) for k in range(3)]
    assert fast == [False, True, True] and guard.excess == pytest.approx(30.0)
    # a light grip's chattering contact reads a fast slide high and low in turn: 2 of 3
    # frames over the threshold report it; every frame in a row (min_frames_over=3) never
    for need, expect in ((2, [False, False, True]), (3, [False, False, False])):
        g = DropGuard(DropGuardConfig(threshold=25.0, frames=3, min_frames_over=need))
        seen = [bool(g.update(v, 0.0, 8.0, 0.01 * k)) for k, v in enumerate([30.0, 10.0, 30.0])]
        assert seen == expect
    # a single spike is not a slide
    guard.reset()
    assert not any(guard.update(v, 0.0, 8.0, 0.01 * k) for k, v in enumerate([60.0, 1, 1, 1]))
    # a slow slide, 10 mm/s beyond the rotation: reported once about 8 mm have slid
    guard.reset()
    k = next(k for k in range(1000) if guard.update(10.0 + 42.0, 300.0, 8.0, 0.01 * k))
    assert 0.8 <= 0.01 * k <= 0.82 and guard.slide_mm == pytest.approx(8.0, abs=0.11)
    guard.reset()
    assert guard.update(float("nan"), 0.0, 8.0) == ""  # an invalid reading is no evidence


def test_a_grip_change_the_arrays_measure_is_no_slide():
    guard = DropGuard(DropGuardConfig(threshold=6.0, frames=1, force_rate_gain=0.05))
    # (frames=1: any unexplained reading above 6 a.u. would be reported at once)
    # the pads' pressures fall from 2000 to 1600 kPa-taxels in 10 ms: 5 N per pad in
    # 0.01 s = 500 N/s, which the dynamic channels feel as 0.05 * 500 = 25 a.u.
    assert guard.update(0.0, 0.0, 6.0, 0.00, 2000.0) == ""
    assert guard.update(24.0, 0.0, 6.0, 0.01, 1600.0) == ""
    assert guard.excess == pytest.approx(24.0 - 25.0)


def test_the_footprint_radius_of_a_stripe():
    img = np.zeros((2, 7, 4))
    img[:, :, 1:3] = 10.0  # a 10 mm wide stripe along the pad (7 rows x 5 mm)
    # mean distance of the 14 taxel centres from the centroid: rows at 0, +-5, +-10,
    # +-15 mm, columns at +-2.5 mm
    rows = np.array([-15, -10, -5, 0, 5, 10, 15], float)
    expect = np.mean(np.hypot(rows, 2.5))
    assert footprint_radius_mm(img) == pytest.approx(expect)
    assert np.isnan(footprint_radius_mm(np.zeros((2, 7, 4))))


def _slide_trial(guard: bool):
    # heavy, slippery and gripped near its centre of mass: at this opening the weight
    # along the pads (4.9 N) exceeds the grasp's sliding limit before gravity's torque
    # turns the bar, so it slides out of the fingers instead of pivoting
    obj = ObjectSpec(mass_kg=0.5, friction=0.4, grasp_offset_mm=15.0)
    spec = TrialSpec(
        seed=3,
        object=obj,
        object_set="slide",
        target_deg=120.0,
        open_force_n=1.0,
        command_latency_s=0.01,
        sensing_delay_steps=1,
        initial_deg=10.0,
    )
    protocol = PivotProtocol(drop_guard=DropGuardConfig(enabled=guard))
    return run_episode(
        trial_world(PivotWorldConfig(), spec), ReactiveClose(protocol), spec, EndRules()
    )


def test_the_guard_closes_on_a_slide_that_drops_the_bar_without_it():
    unguarded = _slide_trial(guard=False)
    assert unguarded.dropped and unguarded.drop_risk == ""
    guarded = _slide_trial(guard=True)
    assert not guarded.dropped
    assert guarded.drop_risk.startswith("drop risk") and guarded.closed_at_s < 0.2
    # the bar was caught where it was: it had hardly turned
    assert abs(guarded.final_deg - 10.0) < 3.0


def test_each_slip_has_its_own_slide_budget_and_the_trial_a_total():
    cfg = DropGuardConfig(threshold=1e3, noise_floor=0.0, max_slide_mm=4.0, max_total_slide_mm=6.0)
    guard = DropGuard(cfg)
    # 10 a.u. of unexplained reading = 10 mm/s: 3.5 mm in 0.35 s, under the phase budget
    assert all(guard.update(10.0, 0.0, 6.0, 0.01 * k) == "" for k in range(36))
    assert guard.slide_mm == pytest.approx(3.5, abs=0.01) and not guard.spent
    guard.new_phase()  # a correction: the phase starts at 0, the trial's total goes on
    assert guard.slide_mm == 0.0 and guard.total_slide_mm == pytest.approx(3.5, abs=0.01)
    k = next(k for k in range(100) if guard.update(10.0, 0.0, 6.0, 1.0 + 0.01 * k))
    # reported once the total passes 6 mm, with only about 2.5 mm in this phase
    assert guard.total_slide_mm > 6.0 and guard.slide_mm == pytest.approx(2.6, abs=0.11)
    assert guard.spent and 0.25 <= 0.01 * k <= 0.27
