"""The hand's episode runner (slipkit.hand.experiments.episode) against a fake world: phases
end on Done, on their stop rule or after their duration; a drop stops a watching phase
before the world steps; the movement starts with a phase's first command; only a
TruthObserver is given the truth, before its step."""

from __future__ import annotations

from dataclasses import dataclass

from slipkit.core.control import Action, Done
from slipkit.hand.experiments.episode import (
    HoldTargets,
    Phase,
    TruthObserver,
    command,
    run_episode,
)


@dataclass(frozen=True)
class _Truth:
    k: int
    dropped: bool


class _FakeWorld:
    """Counts steps; the object drops once ``drop_at`` steps have run."""

    def __init__(self, drop_at: int = 10**9) -> None:
        self.k = 0
        self.drop_at = drop_at
        self.sent: list = []

    def step(self, cmd):
        self.sent.append(cmd)
        self.k += 1
        return self.k

    def ground_truth(self) -> _Truth:
        return _Truth(self.k, self.k >= self.drop_at)


class _DoneAfter:
    name = "done-after"

    def __init__(self, n: int) -> None:
        self.n, self.i = n, 0

    def step(self, obs) -> Action:
        self.i += 1
        events = (Done(float(obs)),) if self.i >= self.n else ()
        return Action(command((0.1 * self.i, 0.0, 0.0)), events)

    def diagnostics(self):
        return None


class _Oracle(_DoneAfter):
    def __init__(self) -> None:
        super().__init__(10**9)
        self.seen: list[tuple[int, int]] = []

    def observe_truth(self, truth) -> None:
        self.seen.append((truth.k, self.i))


def test_a_phase_ends_on_done_and_the_next_keeps_the_last_command():
    world = _FakeWorld()
    ep = run_episode(world, 0, [Phase(_DoneAfter(3), 100), Phase(HoldTargets(), 4)])
    assert [p.steps for p in ep.phases] == [3, 4] and ep.completed
    assert ep.phases[0].done is not None and ep.phases[1].done is None
    # the keeping phase sends the done phase's last command 4 more times
    assert world.sent[3:] == [world.sent[2]] * 4 and ep.obs == 7


def test_needs_done_ends_the_episode_and_until_stops_after_the_world_step():
    world = _FakeWorld()
    ep = run_episode(world, 0, [Phase(_DoneAfter(50), 5, needs_done=True), Phase(HoldTargets(), 9)])
    assert not ep.completed and len(ep.phases) == 1 and world.k == 5
    world = _FakeWorld()
    ep = run_episode(world, 0, [Phase(HoldTargets((1, 2, 3)), 100, until=lambda f: f.step == 6)])
    assert ep.phases[0].steps == 7 and world.k == 7


def test_start_movement_only_on_the_first_command_and_a_drop_stops_before_stepping():
    world = _FakeWorld(drop_at=5)
    frames = []
    ep = run_episode(
        world,
        0,
        [
            Phase(
                HoldTargets((0, 0, 0)),
                100,
                on_frame=frames.append,
                start_movement=True,
                stop_on_drop=True,
            )
        ],
    )
    assert [c.play_movement for c in world.sent] == [True, False, False, False, False]
    assert ep.phases[0].dropped and world.k == 5
    # the frame that shows the drop is recorded, without a world step after it
    assert frames[-1].truth.dropped and frames[-1].next_truth is None
    assert [f.truth.k for f in frames] == [0, 1, 2, 3, 4, 5]


def test_only_a_truth_observer_sees_the_truth_and_before_its_step():
    oracle = _Oracle()
    assert isinstance(oracle, TruthObserver) and not isinstance(_DoneAfter(1), TruthObserver)
    run_episode(_FakeWorld(), 0, [Phase(oracle, 4)])
    assert oracle.seen == [(0, 0), (1, 1), (2, 2), (3, 3)]
