"""Seeing pivot trials: MP4 videos, Rerun recordings and replays in MuJoCo's viewer.

Trials are deterministic in their :class:`~slipkit.pivot.experiments.episode.TrialSpec`, so
every picture here comes from a *replay* of the trial through the one episode runner
(:func:`replay_trial`): the same world, seed and controller give the same trial the
evaluation recorded. Each replayed frame keeps what the controller saw and did (the taxel
images, the angle estimate, the model's latest prediction, the command) next to the truth.

* :func:`trial_video`: the scene (MuJoCo's off-screen renderer) with both 4 x 7 taxel pads
  animated beside it, as an MP4;
* :func:`log_rerun`: the scene, the taxel images, the true and estimated angle, the
  prediction and the commanded closing of one trial into a Rerun recording (``.rrd``);
* :func:`write_trial_media`: the evaluation's hook, a few trials of every method;
* :func:`view_run_trial`: ``slipkit view RUN_DIR --trial N``, a trial of ``trials.jsonl``
  replayed in MuJoCo's viewer (needs a display).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError
from slipkit.core.render import SceneRenderer, heat_panel, require_display, side_by_side, write_mp4
from slipkit.pivot.control.catalog import ControllerSpec
from slipkit.pivot.experiments.episode import (
    EndRules,
    TrialResult,
    TrialSpec,
    run_episode,
    trial_world,
)
from slipkit.pivot.interface import CONTROL_DT_S
from slipkit.pivot.model.runtime import PredictiveModel

__all__ = [
    "TrialFrame",
    "Replay",
    "replay_trial",
    "trial_video",
    "log_rerun",
    "write_trial_media",
    "view_run_trial",
    "pivot_camera",
]

VIDEO_FPS = 12.5  # every 8th control period: rendering costs tens of ms a frame on a CPU


@dataclass(frozen=True)
class TrialFrame:
    """One control period of a replayed trial."""

    time_s: float
    angle_deg: float
    estimate_deg: float
    prediction_deg: float  # the model's latest predicted rotation, 20 steps ahead (nan: none)
    command: float  # the closing value commanded this period (nan: none)
    grip_closing: float
    taxels_kpa: np.ndarray  # (2, rows, cols)


class _TapModel:
    """The predictive model, remembering its latest prediction."""

    def __init__(self, model: PredictiveModel) -> None:
        self._model = model
        self.last = math.nan

    def __getattr__(self, name: str) -> Any:
        return getattr(self._model, name)

    def predict(self, x):
        out = self._model.predict(x)
        self.last = float(np.asarray(out).reshape(-1)[-1])
        return out


class _TapController:
    """A controller, remembering the command of its latest action."""

    def __init__(self, controller) -> None:
        self._controller = controller
        self.command = math.nan

    def __getattr__(self, name: str) -> Any:
        return getattr(self._controller, name)

    def step(self, obs):
        action = self._controller.step(obs)
        self.command = math.nan if action.command is None else float(action.command)
        return action


@dataclass
class Replay:
    """A replayed trial: its result and its frames."""

    result: TrialResult
    frames: list[TrialFrame] = field(default_factory=list)


def replay_trial(
    world_cfg,
    spec: TrialSpec,
    method: ControllerSpec,
    model_path: str | None,
    rules: EndRules,
    on_frame: Callable[[Any, TrialFrame], None] | None = None,
) -> Replay:
    """Run the trial again; ``on_frame(world, frame)`` sees every frame with the world in
    the state the controller's observation shows (to render it or sync a viewer)."""
    world = trial_world(world_cfg, spec)
    model = _TapModel(PredictiveModel(model_path)) if method.needs_model else None
    ctrl = _TapController(method.build(model))
    frames: list[TrialFrame] = []

    def hook(obs, truth, diag) -> None:
        frame = TrialFrame(
            obs.time_s, truth.angle_deg, diag.estimate_deg,
            model.last if model is not None else math.nan, ctrl.command,
            float(obs.grip_closing), np.asarray(obs.taxels_kpa, float).copy(),
        )  # fmt: skip
        frames.append(frame)
        if on_frame is not None:
            on_frame(world, frame)

    result = run_episode(world, ctrl, spec, rules, on_frame=hook)
    return Replay(result, frames)


class _Renderer:
    """Scene + taxel panel frames for a video, every ``every``-th control period."""

    def __init__(self, full_scale_kpa: float, every: int, size: tuple[int, int]) -> None:
        self.full_scale, self.every, self.size = full_scale_kpa, every, size
        self.scene: SceneRenderer | None = None
        self.images: list[np.ndarray] = []
        self._k = 0

    def __call__(self, world, frame: TrialFrame) -> None:
        k, self._k = self._k, self._k + 1
        if k % self.every:
            return
        if self.scene is None:
            self.scene = SceneRenderer(world.model, *self.size, **pivot_camera(world))
            # colour scale: the first frame's (the firm hold's) highest pressure
            self.vmax = max(float(frame.taxels_kpa.max()), 1e-3)
        scene = self.scene.frame(world.data)
        pads = [frame.taxels_kpa[0], frame.taxels_kpa[1]]  # rows: palm (top) to tip
        self.images.append(side_by_side(scene, heat_panel(pads, self.vmax, scene.shape[0])))

    def close(self) -> None:
        if self.scene is not None:
            self.scene.close()


def pivot_camera(world) -> dict:
    """A side view of the gripper and the bar (the bar turns in the x-z plane)."""
    return {
        "lookat": np.asarray(world.data.site("tcp").xpos, float).copy(),
        "distance": 0.45,
        "azimuth": 90.0,
        "elevation": -5.0,
    }


def _render_replay(world_cfg, spec, method, model_path, rules, every, size):
    renderer = _Renderer(world_cfg.tactile.full_scale_kpa, every, size)
    try:
        replay = replay_trial(world_cfg, spec, method, model_path, rules, on_frame=renderer)
    finally:
        renderer.close()
    return replay, renderer.images


def trial_video(
    path: str | Path,
    world_cfg,
    spec: TrialSpec,
    method: ControllerSpec,
    model_path: str | None,
    rules: EndRules,
    size: tuple[int, int] = (320, 240),
) -> tuple[Path, Replay]:
    """An MP4 of one trial: the scene and both taxel pads (colour: 0 .. the firm hold's
    highest pressure)."""
    every = max(1, int(round(1.0 / (VIDEO_FPS * CONTROL_DT_S))))
    replay, images = _render_replay(world_cfg, spec, method, model_path, rules, every, size)
    return write_mp4(path, images, fps=1.0 / (every * CONTROL_DT_S)), replay


def log_rerun(rec, prefix: str, replay: Replay, images: Sequence[np.ndarray] = ()) -> None:
    """Log one replayed trial under entity ``prefix``: ``angle/true``, ``angle/estimate``,
    ``prediction/v20``, ``command/closing``, ``grip/closing``, ``taxels/left|right`` and,
    when given, the video's ``scene`` images (at their own rate)."""
    import rerun as rr

    every = max(1, len(replay.frames) // max(1, len(images))) if images else 0
    for k, f in enumerate(replay.frames):
        rec.set_time("time", duration=f.time_s)
        rec.log(f"{prefix}/angle/true", rr.Scalars(f.angle_deg))
        for name, value in (("angle/estimate", f.estimate_deg), ("prediction/v20", f.prediction_deg),
                            ("command/closing", f.command), ("grip/closing", f.grip_closing)):  # fmt: skip
            if math.isfinite(value):
                rec.log(f"{prefix}/{name}", rr.Scalars(value))
        rec.log(f"{prefix}/taxels/left", rr.Tensor(f.taxels_kpa[0], dim_names=("row", "col")))
        rec.log(f"{prefix}/taxels/right", rr.Tensor(f.taxels_kpa[1], dim_names=("row", "col")))
        if images and k % every == 0 and k // every < len(images):
            rec.log(f"{prefix}/scene", rr.Image(images[k // every][:, : images[0].shape[1] // 2]))


def write_trial_media(
    world_cfg,
    trials: Sequence[tuple[TrialSpec, Sequence[ControllerSpec]]],
    model_path: str | None,
    rules: EndRules,
    out: str | Path,
    rerun_path: str = "",
) -> list[Path]:
    """Videos ``out/videos/<method>-<k>.mp4`` of the given trials for every method, and with
    ``rerun_path`` the same trials in one Rerun recording. Returns the video paths."""
    out = Path(out)
    rec = None
    if rerun_path:
        import rerun as rr

        rec = rr.RecordingStream("slipkit_pivot")
        rec.save(str(rerun_path))
    paths = []
    every = max(1, int(round(1.0 / (VIDEO_FPS * CONTROL_DT_S))))
    try:
        for k, (spec, methods) in enumerate(trials):
            for method in methods:
                replay, images = _render_replay(
                    world_cfg, spec, method, model_path, rules, every, (320, 240)
                )
                paths.append(write_mp4(out / "videos" / f"{method.kind}-{k}.mp4", images,
                                       fps=1.0 / (every * CONTROL_DT_S)))  # fmt: skip
                if rec is not None:
                    log_rerun(rec, f"trial{k}/{method.kind}", replay, images)
    finally:
        if rec is not None:
            rec.flush()
            rec.disconnect()
    return paths


def _controller_from_record(record: dict) -> ControllerSpec:
    from slipkit.core.config import from_dict
    from slipkit.pivot.control.corrective import CorrectiveConfig
    from slipkit.pivot.control.lookahead import LookaheadFit

    fit = record.get("fit")
    config = record.get("config")
    return ControllerSpec(
        record["kind"],
        targets=tuple(record.get("targets", ())),
        times=tuple(record.get("times", ())),
        steps=record.get("steps"),
        fit=LookaheadFit(**{k: tuple(v) if isinstance(v, list) else v for k, v in fit.items()})
        if fit
        else None,
        corrective=from_dict(CorrectiveConfig, config, "config") if config else None,
    )


def run_trial_row(run: Path, trial: int) -> dict:
    """Row ``trial`` (0-based) of a run folder's ``trials.jsonl``."""
    path = Path(run) / "trials.jsonl"
    if not path.is_file():
        raise ConfigError(f"{path}: missing (not an evaluation run folder)")
    rows = [line for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    if not 0 <= trial < len(rows):
        raise ConfigError(f"--trial {trial}: the run has trials 0..{len(rows) - 1}")
    return json.loads(rows[trial])


def view_run_trial(run, trial: int, specs: Sequence[TrialSpec], world_cfg, model_path, rules,
                   show: bool = True) -> Replay:  # fmt: skip
    """Replay trial ``trial`` of ``run/trials.jsonl`` (its spec found among ``specs`` by
    seed and object set, its controller in ``run/controllers.json``); with ``show`` in
    MuJoCo's viewer at real time, else off-screen only (tests)."""
    row = run_trial_row(run, trial)
    matches = [s for s in specs if s.seed == row["seed"] and s.object_set == row["object_set"]]
    if not matches:
        raise ConfigError(
            f"trial {trial}: its draw is not among the run's trials (config changed?)"
        )
    records = json.loads((Path(run) / "controllers.json").read_text())["methods"]
    method = next(_controller_from_record(r) for r in records if r["kind"] == row["method"])
    if not show:
        return replay_trial(world_cfg, matches[0], method, model_path, rules)
    require_display()
    import mujoco.viewer

    state: dict[str, Any] = {}

    def sync(world, frame: TrialFrame) -> None:
        if "viewer" not in state:
            state["viewer"] = mujoco.viewer.launch_passive(world.model, world.data)
        state["viewer"].sync()
        time.sleep(CONTROL_DT_S)

    try:
        return replay_trial(world_cfg, matches[0], method, model_path, rules, on_frame=sync)
    finally:
        if "viewer" in state:
            state["viewer"].close()
