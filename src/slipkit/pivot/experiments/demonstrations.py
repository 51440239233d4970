"""Demonstrations of a gravity-driven slip, recorded exactly as paper 000 describes.

Protocol (section III): the gripper holds the object; the end-effector is given an initial
rotation of 10 degrees; the gripper opens slightly so the object slips under gravity;
recording at 100 Hz ends as soon as the object has rotated more than 180 degrees. The
protocol runs as a scripted controller (:class:`Demonstrator`) through the pivot task's
one episode runner (:func:`~slipkit.pivot.experiments.episode.run_episode`), whose frame
callback records the frames. Labels
are the object's absolute rotation mapped from its accelerometer (the true angle is kept
too). Samples with a label below 0 or above 180 degrees are removed when the dataset is
loaded (:mod:`slipkit.pivot.data.dataset`), not here, so the raw record stays complete.

Objects (:attr:`DemoConfig.objects`):

* ``paper`` (the paper's protocol, one object family): every demonstration draws its
  object from the stated training ranges below (mass, length, grasp offset, friction,
  thickness around the default bar) and its opening as an absolute grip force
  (``open_force_n``);
* ``distribution``: ``n_objects`` objects drawn from the documented object distribution
  (:mod:`slipkit.pivot.distribution`) with a training seed (``object_seed``; the seed
  policy refuses evaluation seeds), demonstration ``e`` on object ``e % n_objects``. A
  heavier or slicker object needs a different opening, so the opening is chosen per
  object from the validated friction law (:mod:`slipkit.pivot.feasibility`): a random
  fraction (``open_fraction``) of the way from the sliding limit ``m g / (2 mu)`` to the
  force at which the holding torque equals gravity's torque at the start angle. This uses
  the object's mass, friction and grasp offset: the opening is set by the recording
  protocol (teleoperation-like labelled data collection, as an experimenter chooses it
  for each object), not by a controller under evaluation, which never knows the object;
* ``unseen``: the same from an evaluation seed (``object_seed`` >= 10000), to measure a
  model on objects it never saw; :func:`slipkit.pivot.experiments.predictive.train_pipeline`
  refuses to train on such a dataset.

A draw that does not slip through 180 degrees (stalls, or the bar slides out of the
fingers) is recorded as a rejected attempt and redrawn (a new opening; in ``paper`` mode
also a new object), as an experimenter would repeat it; the number of attempts is kept in
the episode's metadata.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, param, to_dict, validate
from slipkit.core.control import Action, Done
from slipkit.core.executor import make_executor
from slipkit.core.lerobot import DatasetError, atomic_write, read_info
from slipkit.core.progress import progress as progress_bar
from slipkit.pivot.control.protocol import Opened, PivotDiagnostics
from slipkit.pivot.data.lerobot import Stager, finalize, read_dataset
from slipkit.pivot.distribution import (
    PivotObjectDistribution,
    check_evaluation_seed,
    check_ranges,
    check_training_seed,
    object_at,
)
from slipkit.pivot.experiments.episode import EndRules, TrialSpec, run_episode
from slipkit.pivot.feasibility import G, slip_onset_force_n
from slipkit.pivot.objects import ObjectSpec
from slipkit.pivot.world import PivotWorld

__all__ = [
    "DemoConfig",
    "Demonstrator",
    "DemoDiagnostics",
    "record_demonstration",
    "demo_task",
    "collect",
]

TASK = "rotate the grasped bar by a gravity-driven slip from 10 to 180 degrees"


@dataclass(frozen=True)
class DemoConfig:
    """Demonstration protocol and the training range of objects and openings."""

    episodes: int = param(100, ge=1, le=100000, doc="Demonstrations to record (the paper: 100).")
    seed: int = param(0, ge=0, doc="Base seed; episode e, attempt k uses seed*1e6 + e*100 + k.")
    initial_rotation_deg: float = param(
        10.0, unit="deg", ge=0.0, le=45.0, doc="Initial end-effector rotation."
    )
    hold_s: float = param(0.05, unit="s", ge=0.0, le=5.0, doc="Recorded hold before the opening.")
    open_force_n: tuple[float, ...] = param(
        (1.3, 2.2),
        unit="N",
        gt=0.0,
        le=20.0,
        doc="Range of the slight opening's grip force; it starts above the linear slip limit "
        "mg / (2 mu) of the training range's heaviest, least frictional bar (1.23 N), so a "
        "demonstration is a pivot, not a near-drop.",
    )
    end_angle_deg: float = param(
        180.0, unit="deg", ge=90.0, le=270.0, doc="Recording ends past this rotation."
    )
    rest_end_deg: float = param(
        150.0,
        unit="deg",
        ge=30.0,
        le=270.0,
        doc="...or when the object has nearly come to rest past this angle (under Coulomb "
        "friction it stops where gravity's torque falls to the limit, short of 180).",
    )
    rest_speed_deg_s: float = param(
        40.0,
        unit="deg/s",
        gt=0.0,
        le=100.0,
        doc="'Nearly at rest': slower than this (a slow tail near rest is not part of "
        "the paper's 180-degree demonstrations).",
    )
    max_s: float = param(
        4.0,
        unit="s",
        gt=0.5,
        le=30.0,
        doc="A draw still short of the end angle by now is rejected.",
    )
    max_attempts: int = param(20, ge=1, le=1000, doc="Redraws per demonstration before giving up.")
    mass_kg: tuple[float, ...] = param(
        (0.15, 0.25), unit="kg", ge=0.01, le=2.0, doc="Training range: mass."
    )
    length_mm: tuple[float, ...] = param(
        (180.0, 220.0), unit="mm", ge=60.0, le=500.0, doc="Training range: length."
    )
    grasp_offset_mm: tuple[float, ...] = param(
        (40.0, 60.0),
        unit="mm",
        ge=0.0,
        le=200.0,
        doc="Training range: grasp offset from the centre of mass.",
    )
    friction: tuple[float, ...] = param(
        (1.0, 1.4), ge=0.05, le=2.0, doc="Training range: friction."
    )
    thickness_mm: tuple[float, ...] = param(
        (14.0, 18.0), unit="mm", ge=4.0, le=60.0, doc="Training range: thickness."
    )
    objects: str = param(
        "paper",
        choices=("paper", "distribution", "unseen"),
        doc="paper: the paper's protocol, objects from the training ranges (mass_kg to "
        "thickness_mm) and an absolute opening force (open_force_n); distribution: "
        "n_objects objects of the documented object distribution, the opening chosen per "
        "object from the friction law; unseen: the same with an evaluation seed, to measure "
        "a model on objects it never saw (slipkit train refuses these datasets).",
    )
    distribution: PivotObjectDistribution = param(
        PivotObjectDistribution(), doc="distribution: the object distribution drawn from."
    )
    n_objects: int = param(
        20,
        ge=1,
        le=10000,
        doc="distribution: distinct objects; demonstration e uses object e mod n_objects.",
    )
    object_seed: int = param(
        0,
        ge=0,
        doc="distribution: training seed of the objects (< 10000); unseen: an evaluation "
        "seed (>= 10000): the seed policy.",
    )
    open_fraction: tuple[float, ...] = param(
        (0.25, 0.55),
        ge=0.0,
        le=1.0,
        doc="distribution: the opening's grip force, as a fraction of the way from the "
        "sliding limit m g / (2 mu) to the force at which the bar starts to turn at the "
        "start angle (uniform).",
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.objects == "distribution":
            check_training_seed(self.object_seed, "object_seed")
        if self.objects == "unseen":
            check_evaluation_seed(self.object_seed, "object_seed")
        check_ranges(
            self,
            ("open_force_n", "mass_kg", "length_mm", "grasp_offset_mm", "friction")
            + ("thickness_mm", "open_fraction"),
        )

    def draw_object(self, rng: np.random.Generator, base: ObjectSpec) -> ObjectSpec:
        u = lambda r: float(rng.uniform(r[0], r[1]))  # noqa: E731
        length = u(self.length_mm)
        return base.with_(
            name=f"{base.name}-train",
            mass_kg=u(self.mass_kg),
            length_mm=length,
            grasp_offset_mm=min(u(self.grasp_offset_mm), length / 2 - 10.0),
            friction=u(self.friction),
            thickness_mm=u(self.thickness_mm),
        )

    def paper(self) -> DemoConfig:
        """The paper's protocol (section III): 100 demonstrations of one object family."""
        return dataclasses.replace(self, episodes=100, objects="paper")

    def demonstration_object(self, episode: int, rng: np.random.Generator, base: ObjectSpec):
        """The object of one attempt at demonstration ``episode``."""
        if self.objects == "paper":
            return self.draw_object(rng, base)
        return object_at(episode % self.n_objects, self.object_seed, self.distribution)

    def open_force(self, rng: np.random.Generator, obj: ObjectSpec, world_cfg) -> float:
        """The grip force (N per pad) of one attempt's slight opening on ``obj``."""
        if self.objects == "paper":
            return float(rng.uniform(*self.open_force_n))
        sliding = obj.mass_kg * G / (2.0 * obj.friction)
        onset = min(
            slip_onset_force_n(obj, world_cfg, self.initial_rotation_deg), world_cfg.hold_force_n
        )
        return float(sliding + rng.uniform(*self.open_fraction) * (onset - sliding))


@dataclass(frozen=True)
class DemoDiagnostics(PivotDiagnostics):
    """The demonstrator's diagnostics; ``commanded`` is the closing value in force while
    the frame was sensed (before this step's command): the dataset's ``command``."""

    commanded: int = 0


class Demonstrator:
    """The demonstration protocol as a scripted controller (a
    :class:`~slipkit.pivot.control.protocol.PivotController`-protocol object).

    A demonstration is teleoperation-like: labelled data collection, not a controller
    under evaluation. The demonstrator holds for ``hold_frames`` frames, then opens to the
    ``open_position`` the recording protocol gives it (through
    :attr:`~slipkit.pivot.experiments.episode.TrialSpec.open_position`: the closing value
    of the drawn grip force on the drawn object, as the experimenter sets it) with
    :class:`~slipkit.pivot.control.protocol.Opened` and
    :class:`~slipkit.core.control.Done`: it commands nothing more; the runner's recording
    rule (:attr:`~slipkit.pivot.experiments.episode.EndRules.end_angle_deg`), a drop or the
    step cap end the recording.
    """

    name = "demonstrator"

    def __init__(self, hold_position: int, hold_frames: int) -> None:
        self.hold_position = int(hold_position)
        self.hold_frames = int(hold_frames)
        self.reset(0.0, 0.0, self.hold_position)

    def reset(self, target_deg: float, initial_deg: float, open_position: int) -> None:
        self.open_position = int(open_position)
        self.frame = 0
        self.sent = self.commanded = self.hold_position
        self.t_open = math.nan

    def step(self, obs) -> Action[int]:
        self.commanded = self.sent  # in force while this frame was sensed
        frame, self.frame = self.frame, self.frame + 1
        if frame != self.hold_frames:
            return Action()
        self.sent, self.t_open = self.open_position, obs.time_s
        t = obs.time_s
        return Action(self.open_position, (Opened(t, self.open_position), Done(t)))

    def diagnostics(self) -> DemoDiagnostics:
        return DemoDiagnostics(
            phase="hold" if math.isnan(self.t_open) else "slip",
            estimate_deg=math.nan,
            t_open=self.t_open,
            t_close=math.nan,
            angle_at_close_deg=math.nan,
            extra_counts=0,
            response_delay_s=math.nan,
            commanded=self.commanded,
        )


def _outcome(truth, rules: EndRules) -> str:
    """How a recording ended, from its last frame's truth (the runner's end rules)."""
    if truth.dropped:
        return "dropped"
    return "done" if rules.past_end_angle(truth) else "timeout"


def _demo_spec(world, cfg: DemoConfig, seed: int, obj: ObjectSpec, force_n: float, opening: int):
    return TrialSpec(
        seed=seed,
        object=obj,
        object_set="demonstrations",
        target_deg=cfg.end_angle_deg,
        open_force_n=force_n,
        command_latency_s=world.config.gripper.command_latency_s,
        sensing_delay_steps=world.config.sensing_delay_steps,
        initial_deg=cfg.initial_rotation_deg,
        known_start_deg=cfg.initial_rotation_deg,
        open_position=opening,
    )


def _record(world, demonstrator: Demonstrator, spec: TrialSpec, rules: EndRules) -> list:
    """One attempt's frames: (observation, truth, command in force) per frame."""
    frames: list[tuple] = []
    run_episode(
        world,
        demonstrator,
        spec,
        rules,
        on_frame=lambda o, t, d: frames.append((o, t, d.commanded)),
    )
    return frames


def record_demonstration(world, cfg: DemoConfig, episode: int) -> dict:
    """Record demonstration ``episode`` (deterministic in ``cfg.seed`` and ``episode``).

    Each attempt is one :func:`~slipkit.pivot.experiments.episode.run_episode` of a
    :class:`Demonstrator`; its frame callback records the frames.
    Returns a dict of per-frame arrays (``static`` (T, 56), ``dynamic`` (T, 2),
    ``ee_angle`` (T,), ``grip_closing`` (T,), ``accelerometer`` (T, 3), ``command`` (T,),
    ``accel_angle`` (T,), ``true_angle`` (T,), ``timestamp`` (T,)) and ``meta``.
    """
    base = world.config.object
    n_hold = int(round(cfg.hold_s / world.control_dt_s))
    rules = EndRules(
        max_steps=int(round(cfg.max_s / world.control_dt_s)) + n_hold,
        end_angle_deg=cfg.end_angle_deg,
        rest_end_deg=cfg.rest_end_deg,
        rest_speed_deg_s=cfg.rest_speed_deg_s,
    )
    for attempt in range(cfg.max_attempts):
        seed = cfg.seed * 1_000_000 + episode * 100 + attempt
        rng = np.random.default_rng(seed)
        obj = cfg.demonstration_object(episode, rng, base)
        open_force = cfg.open_force(rng, obj, world.config)
        hold = world.closing_for_force(world.config.hold_force_n, obj)
        opening = world.closing_for_force(open_force, obj)
        spec = _demo_spec(world, cfg, seed, obj, open_force, opening)
        frames = _record(world, Demonstrator(hold, n_hold), spec, rules)
        outcome = _outcome(frames[-1][1], rules)
        if outcome == "done":
            break
    meta = {
        "episode_index": episode,
        "seed": seed,
        "attempts": attempt + 1,
        "outcome": outcome,
        "object": to_dict(obj),
        "open_force_n": open_force,
        "open_closing": opening,
        "hold_closing": hold,
    }
    return _episode_arrays(frames, world.control_dt_s, meta)


def _episode_arrays(frames: list[tuple], dt_s: float, meta: dict) -> dict:
    return {
        "static": np.stack([f[0].taxels_kpa.reshape(-1) for f in frames]).astype(np.float32),
        "dynamic": np.stack([f[0].dynamic for f in frames]).astype(np.float32),
        "ee_angle": np.array([f[0].ee_angle_deg for f in frames], np.float32),
        "grip_closing": np.array([f[0].grip_closing for f in frames], np.float32),
        "accelerometer": np.stack([f[0].accelerometer_m_s2 for f in frames]).astype(np.float32),
        "command": np.array([f[2] for f in frames], np.float32),
        "accel_angle": np.array([f[1].accel_angle_deg for f in frames], np.float32),
        "true_angle": np.array([f[1].angle_deg for f in frames], np.float32),
        # the recording clock (frame index / 100 Hz); each observation arrives
        # ``sensing_delay_steps`` after it was measured, as on the robot
        "timestamp": (np.arange(len(frames)) * dt_s).astype(np.float32),
        "meta": meta,
    }


def demo_task(args: tuple) -> dict:
    """Executor task: ``(world_config, demo_config, episode)`` -> one recorded demonstration."""
    world_cfg, demo_cfg, episode = args
    return record_demonstration(PivotWorld(world_cfg), demo_cfg, episode)


def _resumable(out: Path, configs: dict, stager: Stager, say) -> dict | None:
    """The committed dataset's info if it is complete, valid and of these configs (the
    collection is done); None to record (and resume). Other configs are refused."""
    cfg_path = stager.dir / "configs.json"
    if (out / "meta" / "info.json").is_file():
        info = read_info(out)
        recorded = (info.get("slipkit") or {}).get("configs")
        if recorded != configs:
            raise ConfigError(
                f"{out} holds a dataset recorded with other configs; use another --out or delete it"
            )
        if (info.get("slipkit") or {}).get("complete"):
            try:
                read_dataset(out, world=configs["world"])
            except DatasetError:
                if not cfg_path.is_file():
                    raise  # damaged, and nothing staged to rebuild it from
            else:
                stager.clear()  # left over from a collection stopped while cleaning up
                say(
                    f"[collect] {out} is already a complete dataset of {info['total_episodes']} episodes"
                )
                return info
    if cfg_path.is_file():
        try:
            previous = json.loads(cfg_path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise ConfigError(
                f"{cfg_path}: not valid JSON; delete {out} and collect again"
            ) from None
        if previous != configs:
            raise ConfigError(
                f"{out} holds a collection with other configs; use another --out or delete it"
            )
    return None


def collect(world_cfg, demo_cfg: DemoConfig, out, executor_cfg=None, progress=None) -> dict:
    """Record ``demo_cfg.episodes`` demonstrations into a LeRobot v3 dataset at ``out``.

    Already staged episodes (an earlier, interrupted run with the same configs) are kept
    and only the missing ones are recorded. On Ctrl-C the episodes finished so far are
    turned into a readable partial dataset before the interruption propagates.
    ``progress``: a callable for one message per finished episode (default, or ``print``:
    a progress bar on a terminal, plain lines otherwise).
    """
    out = Path(out)
    configs = json.loads(
        json.dumps({"world": to_dict(world_cfg), "demonstrations": to_dict(demo_cfg)})
    )
    out.mkdir(parents=True, exist_ok=True)
    stager = Stager(out)
    if progress is print:
        progress = None  # the bar (or its plain lines) instead of a line per episode
    say = progress or (lambda m: print(m, flush=True))
    info = _resumable(out, configs, stager, say)
    if info is not None:
        return info
    stager.dir.mkdir(parents=True, exist_ok=True)
    atomic_write(stager.dir / "configs.json", lambda p: p.write_text(json.dumps(configs, indent=2)))
    done = stager.done()
    todo = [e for e in range(demo_cfg.episodes) if e not in done]
    extra = {"configs": configs, "task_description": TASK}
    if done:
        say(f"[collect] resuming: {len(done)} episodes already recorded, {len(todo)} to go")

    def _finalize():
        return finalize(out, TASK, extra_info=extra, expected_episodes=demo_cfg.episodes)

    try:
        _record_all(world_cfg, demo_cfg, todo, len(done), stager, executor_cfg, progress)
    except KeyboardInterrupt:
        if stager.done():
            _finalize()
            say(
                f"[collect] interrupted: {len(stager.done())} episodes kept in {out}; run again to resume"
            )
        raise
    info = _finalize()
    say(
        f"[collect] dataset {out}: {info['total_episodes']} demonstrations, {info['total_frames']} frames"
    )
    return info


def _record_all(world_cfg, demo_cfg, todo, n_done, stager, executor_cfg, message) -> None:
    """Record the episodes ``todo`` as they finish into the stage; one message or one
    progress step per episode."""
    bar = None if message else progress_bar(demo_cfg.episodes, "collect", n_done, "demos")
    t0, frames = time.perf_counter(), 0
    try:
        with make_executor(executor_cfg) as ex:
            tasks = [(world_cfg, demo_cfg, e) for e in todo]
            for k, (_, episode) in enumerate(ex.imap_unordered(demo_task, tasks), start=1):
                stager.write(episode)
                frames += len(episode["timestamp"])
                if bar is not None:
                    bar.update(1, f"{frames} frames")
                    continue
                elapsed = time.perf_counter() - t0
                message(
                    f"[collect] {n_done + k}/{demo_cfg.episodes} demonstrations, {frames} frames, "
                    f"{elapsed:.1f} s elapsed, ~{elapsed / k * (len(todo) - k):.0f} s to go"
                )
    finally:
        if bar is not None:
            bar.close()
