"""The drop guard: translational slip seen by touch closes the gripper before a drop."""

import pytest

from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.drop_guard import DropGuard, DropGuardConfig
from slipkit.pivot.control.protocol import PivotProtocol
from slipkit.pivot.experiments.episode import EndRules, TrialSpec, run_episode, trial_world
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.world import PivotWorldConfig


def test_rotation_explains_the_dynamic_reading_translation_does_not():
    guard = DropGuard(DropGuardConfig(rotation_mm=12.0, threshold=15.0, frames=3))
    # a fast pivot: 300 deg/s explains 12 mm * 5.24 rad/s = 63 a.u. of sliding
    assert all(guard.update(60.0, 300.0) == "" for _ in range(10))
    # the same reading with the bar (as touch sees it) at rest: a slide along the pads,
    # reported on the third frame in a row
    assert [bool(guard.update(20.0, 0.0)) for _ in range(3)] == [False, False, True]
    assert guard.excess == pytest.approx(20.0)
    guard.reset()
    assert guard.update(float("nan"), 0.0) == ""  # an invalid reading is no evidence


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
