"""The pivot task's one episode runner: it reads events and diagnostics (MuJoCo world)."""

import dataclasses
import math

import numpy as np
import pytest

from slipkit.core.control import Action, Done, Fault
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.lookahead import FixedLookahead
from slipkit.pivot.control.protocol import Opened, PivotDiagnostics, Reclosed, ToolTurned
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


class NanAfter:
    """A fake model: predictions short of any target, NaN from call ``n`` on."""

    def __init__(self, n):
        self.n = n
        self.calls = 0

    def predict(self, x):
        self.calls += 1
        return np.full(20, np.nan if self.calls > self.n else 20.0, np.float32)


def _frames(world, controller, spec, rules):
    frames = []
    r = run_episode(world, controller, spec, rules, on_frame=lambda o, t, d: frames.append((o, t)))
    return r, frames


def test_a_nan_prediction_ends_the_trial_closed_with_the_fault_recorded():
    spec = dataclasses.replace(_spec(120.0), open_force_n=0.5)  # a slip that starts at once
    world = trial_world(PivotWorldConfig(), spec)
    c = FixedLookahead(NanAfter(40), lookahead_steps=10)  # opens at 0.2 s, NaN at 0.61 s
    r, frames = _frames(world, c, spec, EndRules(rest_s=0.8))
    assert "not finite" in r.fault and r.record()["fault"] == r.fault
    assert not r.dropped and not r.truncated and r.v_at_close is None
    assert r.closed_at_s == pytest.approx(0.41, abs=1e-6)
    assert r.open_to_end_s == pytest.approx(0.41 + 0.8, abs=0.011)
    # the bar was turning when the fault struck; the re-close stops it within 3 deg
    at_fault = [t.angle_deg for o, t in frames if o.time_s <= r.t_close + 1e-9][-1]
    assert at_fault > 15.0 and abs(r.final_deg - at_fault) < 3.0
    # the fingers end tighter than during the slip, and the bar is at rest
    assert frames[-1][0].grip_closing > min(o.grip_closing for o, _ in frames) + 1.0
    assert np.ptp([t.angle_deg for _, t in frames[-20:]]) < 0.5


class FaultyScript(Scripted):
    """Opens at 0.2 s and reports a bare Fault (no command) at 0.4 s; notes what it saw."""

    def reset(self, target_deg, initial_deg, open_position):
        super().reset(target_deg, initial_deg, open_position)
        self.last_seen_s = math.nan

    def step(self, obs):
        t = self.last_seen_s = round(obs.time_s, 6)
        if t == 0.4:
            return Action(None, (Fault(t, "sensor timeout"),))
        return super().step(obs)


def test_a_bare_fault_closes_fully_and_the_controller_is_not_stepped_again():
    spec = _spec()
    world = trial_world(PivotWorldConfig(), spec)
    c = FaultyScript(done_at=None)
    r, frames = _frames(world, c, spec, EndRules(rest_s=0.5))
    assert r.fault == "sensor timeout" and not r.dropped and not r.truncated
    assert c.last_seen_s == 0.4  # the runner holds the safe close after the fault
    assert frames[-1][0].time_s == pytest.approx(0.9, abs=0.011)  # 0.5 s after the fault
    assert frames[-1][0].grip_closing > frames[0][0].grip_closing  # closed harder than the hold


class WristScript:
    """Holds closed, re-closes at 0.3 s, then turns the tool by ``turn`` deg at 30 deg/s
    (ToolTurned set points every frame from 0.5 s), says Done 0.5 s after the turn."""

    name = "wrist_script"

    def __init__(self, turn):
        self.turn = turn

    def reset(self, target_deg, initial_deg, open_position):
        self.start = initial_deg
        self.t_close = math.nan

    def step(self, obs):
        t = round(obs.time_s, 6)
        if t == 0.3:
            self.t_close = t
            return Action(255, (Reclosed(t, 255, 10.0),))
        if t >= 0.5:
            point = self.start + math.copysign(min(30.0 * (t - 0.5), abs(self.turn)), self.turn)
            done = t >= 0.5 + abs(self.turn) / 30.0 + 0.5
            events = (ToolTurned(t, point), Done(t)) if done else (ToolTurned(t, point),)
            return Action(255, events)
        return Action()

    def diagnostics(self):
        return PivotDiagnostics("x", 10.0, 0.0, self.t_close, 10.0, 0, math.nan)


@pytest.mark.parametrize("turn", [25.0, -8.0])
def test_the_runner_turns_the_tool_and_the_closed_grip_turns_the_bar_with_it(turn):
    # the wrist recovery's path: ToolTurned events -> PivotCommand.ee_angle_deg; the bar
    # held by the fully closed gripper turns with the tool (no slip in the grip)
    spec = dataclasses.replace(_spec(), open_force_n=None, initial_deg=10.0)
    world = trial_world(PivotWorldConfig(), spec)
    r = run_episode(world, WristScript(turn), spec, EndRules(rest_s=0.3), keep_trace=True)
    assert not r.dropped and not r.truncated
    assert world.ee_angle_deg == pytest.approx(10.0 + turn, abs=0.2)
    assert r.final_deg - r.slip_final_deg == pytest.approx(turn, abs=1.0)
    # where the wrist started: the bar at rest near its start, the tool not yet turned
    assert abs(r.slip_final_deg - 10.0) < 3.0
