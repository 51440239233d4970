"""The hand's one episode runner: place an object, drive a sequence of controllers.

Every hand trial (the hold evaluation's recordings and closed loops, the rigidity grasps and
holds) is a sequence of :class:`Phase` s run by :func:`run_episode`: touch closing, keeping a
grip, the hold controller, the classification probe, a load grip. Each phase steps its
controller until the action carries :class:`~slipkit.core.control.Done` or
:class:`~slipkit.core.control.Fault`, until the phase's own stop rule holds, or for its
number of control periods; a phase's ``on_frame`` callback collects the trace.
:func:`start_episode` randomises the object (mass, grasp depth) and resets the world;
:func:`run_records` runs many trials on an executor and logs their records.

The runner reads the controllers' actions (commands and events) and never writes into a
controller. Ground truth reaches a controller only through :meth:`TruthObserver.observe_truth`
(evaluation only: the oracle bound of the hold evaluation); every other controller sees
observations alone.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from slipkit.core.control import Action, Controller, Done, Event, Fault, first_event
from slipkit.core.runs import run_logged
from slipkit.core.supervisor import SUPERVISOR_PREFIX
from slipkit.hand.interface import HandCommand, HandGroundTruth, HandObservation
from slipkit.hand.movement import Movement
from slipkit.hand.objects import HandObjectSpec
from slipkit.hand.world import HandWorld

__all__ = [
    "Phase",
    "Frame",
    "PhaseEnd",
    "Episode",
    "TruthObserver",
    "HoldTargets",
    "TargetsDiagnostics",
    "run_episode",
    "start_episode",
    "command",
    "run_records",
    "supervisor_faults",
]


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


@runtime_checkable
class TruthObserver(Protocol):
    """A controller that is given the world's ground truth: **evaluation only** (the oracle
    bound of an evaluation, never a controller for a robot). :func:`run_episode` calls
    :meth:`observe_truth` with the truth of the state each observation shows, before the
    controller's ``step``."""

    def observe_truth(self, truth: HandGroundTruth) -> None: ...


@dataclass(frozen=True)
class TargetsDiagnostics:
    """The motor targets a :class:`HoldTargets` keeps (None: the last command)."""

    targets_rad: tuple[float, ...] | None


class HoldTargets:
    """A controller that keeps fixed motor ``targets`` (None: keeps the last command)."""

    name = "hold-targets"

    def __init__(self, targets=None) -> None:
        self._command = None if targets is None else command(targets)

    def step(self, obs: HandObservation) -> Action[HandCommand]:
        return Action(self._command)

    def diagnostics(self) -> TargetsDiagnostics:
        if self._command is None:
            return TargetsDiagnostics(None)
        return TargetsDiagnostics(tuple(float(x) for x in self._command.motor_position_rad))


@dataclass(frozen=True)
class Frame:
    """One control period of a phase: ``obs`` (what the controller saw), ``truth`` (the
    state it shows), ``action``, and after the world step ``next_obs`` / ``next_truth``
    (None when the phase stopped on a drop before stepping). Truths are read only in phases
    that watch them (an ``on_frame``, ``stop_on_drop`` or a :class:`TruthObserver`)."""

    step: int
    obs: HandObservation
    truth: HandGroundTruth | None
    action: Action[HandCommand]
    next_obs: HandObservation | None = None
    next_truth: HandGroundTruth | None = None


@dataclass(frozen=True)
class Phase:
    """One stretch of an episode: ``controller`` for at most ``max_steps`` control periods.

        It ends early when an action carries Done or a controller's Fault (the safety
    supervisor's Fault does not end it: the supervisor holds the grip), when ``until(frame)`` holds after a
        world step, or (``stop_on_drop``) when the observed state shows the object dropped (that
        frame is still passed to ``on_frame``, the world is not stepped). ``start_movement``
        starts the arm's movement with the phase's first command. ``needs_done``: the episode
        ends after this phase unless the phase ended with Done.
    """

    controller: Controller
    max_steps: int
    until: Callable[[Frame], bool] | None = None
    on_frame: Callable[[Frame], None] | None = None
    stop_on_drop: bool = False
    start_movement: bool = False
    needs_done: bool = False


@dataclass(frozen=True)
class PhaseEnd:
    """How a phase ended: control periods it ran, its events, whether it stopped on a drop."""

    steps: int
    events: tuple[Event, ...]
    dropped: bool = False

    @property
    def done(self) -> Done | None:
        return first_event(self.events, Done)

    @property
    def fault(self) -> Fault | None:
        return first_event(self.events, Fault)


@dataclass(frozen=True)
class Episode:
    """The phases that ran (in order), the last observation and the last command sent;
    ``completed``: every phase ran and every ``needs_done`` phase ended with Done."""

    phases: tuple[PhaseEnd, ...]
    obs: HandObservation
    command: HandCommand | None
    completed: bool


def _run_phase(world: HandWorld, obs, cmd, phase: Phase) -> tuple[PhaseEnd, Any, Any]:
    """Step one phase from observation ``obs`` and last command ``cmd``."""
    ctrl = phase.controller
    observer = isinstance(ctrl, TruthObserver)
    watch = observer or phase.stop_on_drop or phase.on_frame is not None
    truth = world.ground_truth() if watch else None
    events: list[Event] = []
    steps = 0
    for k in range(phase.max_steps):
        if observer:
            ctrl.observe_truth(truth)
        action = ctrl.step(obs)
        events.extend(action.events)
        cmd = action.command if action.command is not None else cmd
        if phase.stop_on_drop and truth.dropped:
            if phase.on_frame is not None:
                phase.on_frame(Frame(k, obs, truth, action))
            return PhaseEnd(steps, tuple(events), dropped=True), obs, cmd
        sent = cmd
        if phase.start_movement and k == 0:
            sent = dataclasses.replace(cmd, play_movement=True)
        next_obs = world.step(sent)
        steps += 1
        next_truth = world.ground_truth() if watch else None
        frame = Frame(k, obs, truth, action, next_obs, next_truth)
        if phase.on_frame is not None:
            phase.on_frame(frame)
        obs, truth = next_obs, next_truth
        if action.has(Done) or _controller_fault(action):
            break
        if phase.until is not None and phase.until(frame):
            break
    return PhaseEnd(steps, tuple(events)), obs, cmd


def _controller_fault(action: Action) -> bool:
    """A controller's own Fault ends its phase; the supervisor's does not (the supervisor
    holds the grip and the phase runs on: its end rule still applies)."""
    return any(
        isinstance(e, Fault) and not e.reason.startswith(SUPERVISOR_PREFIX) for e in action.events
    )


def supervisor_faults(events) -> list[Fault]:
    """The supervisor's Fault events among ``events``."""
    return [e for e in events if isinstance(e, Fault) and e.reason.startswith(SUPERVISOR_PREFIX)]


def run_episode(world: HandWorld, obs: HandObservation, phases: Sequence[Phase]) -> Episode:
    """Run ``phases`` in order from observation ``obs`` (e.g. of :func:`start_episode`);
    a ``needs_done`` phase that ends without Done ends the episode."""
    cmd = None
    ends: list[PhaseEnd] = []
    for phase in phases:
        end, obs, cmd = _run_phase(world, obs, cmd, phase)
        ends.append(end)
        if phase.needs_done and end.done is None:
            return Episode(tuple(ends), obs, cmd, completed=False)
    return Episode(tuple(ends), obs, cmd, completed=True)


def run_records(executor, trial, specs: list, log, label: str, into: list[dict]) -> list[dict]:
    """Run ``trial`` over ``specs`` on an executor; each result's ``record()`` goes to the
    results log ``log`` and to ``into`` as it arrives (kept on Ctrl-C)."""

    def sink(result) -> None:
        rec = result.record()
        log(rec)
        into.append(rec)

    run_logged(executor, trial, specs, sink, label)
    return into
