"""The hand's one episode runner: place an object, drive controllers, read their events.

Every hand trial (the hold evaluation's recordings and closed loops, the rigidity grasps and
holds) is built from these steps: :func:`start_episode` randomises the object (mass, grasp
depth) and resets the world, :func:`drive` steps one controller until its action carries
:class:`~slipkit.core.control.Done` or :class:`~slipkit.core.control.Fault` (or a step
cap), :func:`hold_targets` keeps fixed motor targets; :func:`run_records` runs many trials
on an executor and logs their records. Runners read the controllers' events
and ``diagnostics()``, never their attributes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.control import Done, Event, Fault, first_event
from slipkit.core.runs import run_logged
from slipkit.hand.interface import HandCommand, HandObservation
from slipkit.hand.movement import Movement
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorld

__all__ = ["Drive", "start_episode", "drive", "hold_targets", "command", "run_records"]


def command(targets, play_movement: bool = False) -> HandCommand:
    """Motor targets (any sequence of three) as a command."""
    return HandCommand(motor_position_rad=tuple(targets), play_movement=play_movement)


def start_episode(
    world: HandWorld,
    obj: HandObjectSpec,
    seed: int,
    *,
    object_seed: int,
    mass_spread: float,
    depth_jitter_mm: float,
    movement: Movement,
    pull: bool = False,
) -> tuple[HandObservation, HandObjectSpec]:
    """Randomise the object with ``object_seed`` and reset the world with ``seed``."""
    obj = obj.randomised(np.random.default_rng(object_seed), mass_spread, depth_jitter_mm)
    obs = world.reset(seed=seed, object=obj, movement=movement, pull=pull)
    return obs, obj


@dataclass(frozen=True)
class Drive:
    """How a :func:`drive` ended: the last observation and command, steps, all events."""

    obs: HandObservation
    command: HandCommand | None
    steps: int
    events: tuple[Event, ...]

    @property
    def done(self) -> Done | None:
        return first_event(self.events, Done)

    @property
    def fault(self) -> Fault | None:
        return first_event(self.events, Fault)


def drive(world: HandWorld, obs: HandObservation, controller, max_steps: int) -> Drive:
    """Step ``controller`` until its action carries Done or Fault, at most ``max_steps``."""
    events: list[Event] = []
    cmd = None
    steps = 0
    while steps < max_steps:
        action = controller.step(obs)
        cmd = action.command if action.command is not None else cmd
        obs = world.step(cmd)
        steps += 1
        events.extend(action.events)
        if action.has(Done) or action.has(Fault):
            break
    return Drive(obs, cmd, steps, tuple(events))


def hold_targets(world: HandWorld, targets, steps: int) -> HandObservation:
    """Keep motor targets ``targets`` for ``steps`` control periods; the last observation."""
    cmd = command(targets)
    obs = None
    for _ in range(steps):
        obs = world.step(cmd)
    return obs


def run_records(executor, trial, specs: list, log, label: str, into: list[dict]) -> list[dict]:
    """Run ``trial`` over ``specs`` on an executor; each result's ``record()`` goes to the
    results log ``log`` and to ``into`` as it arrives (kept on Ctrl-C)."""

    def sink(result) -> None:
        rec = result.record()
        log(rec)
        into.append(rec)

    run_logged(executor, trial, specs, sink, label)
    return into
