"""The pivot task's one episode runner: it reads events and diagnostics (MuJoCo world)."""

import math

import pytest

from slipkit.core.control import Action, Done
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.protocol import Opened, PivotDiagnostics, Reclosed
from slipkit.pivot.experiments.episode import (
    EndRules,
    TrialResult,
    TrialSpec,
    run_episode,
    trial_world,
)
from slipkit.pivot.objects import DEFAULT_BAR
from slipkit.pivot.world import PivotWorldConfig


def _spec(target_deg=60.0):
    return TrialSpec(
        seed=3,
        object=DEFAULT_BAR,
        object_set="test",
        target_deg=target_deg,
        open_force_n=2.0,
        command_latency_s=0.01,
        sensing_delay_steps=1,
        initial_deg=10.0,
    )


class Scripted:
    """Opens at 0.2 s, re-closes at 0.5 s and 0.9 s, says Done at 1.0 s (or never)."""

    name = "scripted"

    def __init__(self, done_at=1.0):
        self.done_at = done_at

    def reset(self, target_deg, initial_deg, open_position):
        self.open_position = open_position
        self.closes = []

    def step(self, obs):
        t = round(obs.time_s, 6)
        if t == 0.2:
            return Action(self.open_position, (Opened(t, self.open_position),))
        if t in (0.5, 0.9):
            self.closes.append(t)
            return Action(255, (Reclosed(t, 255, 30.0),))
        if self.done_at is not None and t == self.done_at:
            return Action(None, (Done(t),))
        return Action()

    def diagnostics(self):
        t_close = self.closes[0] if self.closes else math.nan
        return PivotDiagnostics("x", 12.0, 0.2, t_close, 30.0, 0, math.nan)


def test_trial_ends_rest_s_after_the_last_reclose_once_done():
    spec = _spec()
    world = trial_world(PivotWorldConfig(), spec)
    r = run_episode(world, Scripted(done_at=1.0), spec, EndRules(rest_s=0.3))
    assert isinstance(r, TrialResult) and not r.truncated
    # last re-close at 0.9 s + 0.3 s of rest: the trial ends 1.0 s after the 0.2 s opening
    assert r.open_to_end_s == pytest.approx(1.0, abs=0.011)
    assert r.closed_at_s == pytest.approx(0.3)  # the first re-close, 0.3 s after opening
    assert r.v_at_close is None and r.final_estimate_deg == 12.0


def test_a_controller_that_never_finishes_is_cut_at_the_step_cap():
    spec = _spec()
    world = trial_world(PivotWorldConfig(), spec)
    r = run_episode(world, Scripted(done_at=None), spec, EndRules(rest_s=0.3, max_steps=150))
    assert r.truncated and r.open_to_end_s == pytest.approx(1.3, abs=0.011)


def test_reactive_trial_overshoots_the_target_and_records_the_trace():
    spec = _spec(60.0)
    world = trial_world(PivotWorldConfig(), spec)
    r = run_episode(world, ReactiveClose(), spec, EndRules(rest_s=0.8), keep_trace=True)
    assert not r.dropped and not r.truncated and math.isfinite(r.closed_at_s)
    # the reactive rule re-closes when touch says 60 deg; the bar turns on during the latency
    assert 60.0 < r.final_deg < 100.0 and r.error_deg == pytest.approx(r.final_deg - 60.0)
    assert r.trace and r.trace[-1][0] == pytest.approx(r.t_close + 0.8, abs=0.011)
    row = r.record()
    assert "trace" not in row and row["final_deg"] == r.final_deg
