"""Videos of hold trials: the hand and the object from MuJoCo's off-screen renderer, the 27
barometers (three fingers, proximal link at the top) animated beside them.

A trial is deterministic in its spec, so a video is a replay through
:func:`~slipkit.hand.experiments.hold_trial.run_trial`; :func:`write_hold_videos` is the hold
evaluation's hook (the first trial of every method, ``videos/<method>.mp4``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slipkit.core.render import SceneRenderer, heat_panel, side_by_side, write_mp4
from slipkit.hand.experiments.hold_trial import ClosedLoopSpec, RecordingSpec, run_trial
from slipkit.hand.interface import CONTROL_DT_S, N_FINGERS, N_SENSORS

__all__ = ["hold_video", "write_hold_videos", "VIDEO_FPS"]

VIDEO_FPS = 10.0  # every 25th control period (250 Hz): rendering costs tens of ms a frame


class _Recorder:
    def __init__(self, every: int, size: tuple[int, int]) -> None:
        self.every, self.size, self._k = every, size, 0
        self.scene: SceneRenderer | None = None
        self.frames: list[np.ndarray] = []
        self.pressures: list[np.ndarray] = []

    def __call__(self, world, frame) -> None:
        k, self._k = self._k, self._k + 1
        if k % self.every:
            return
        if self.scene is None:
            lookat = np.asarray(world.data.body("palm").xpos, float) + [0.0, 0.0, -0.08]
            self.scene = SceneRenderer(world.model, *self.size, lookat=lookat, distance=0.45,
                                       azimuth=120.0, elevation=-15.0)  # fmt: skip
        else:  # the arm moves: follow the palm
            self.scene.camera.lookat[:] = np.asarray(world.data.body("palm").xpos) + [0, 0, -0.08]
        self.frames.append(self.scene.frame(world.data))
        self.pressures.append(np.asarray(frame.obs.pressure, float).reshape(N_FINGERS, N_SENSORS))

    def images(self) -> list[np.ndarray]:
        vmax = max(float(np.max(self.pressures)), 1.0) if self.pressures else 1.0
        out = []
        for scene, p in zip(self.frames, self.pressures, strict=True):
            fingers = [np.repeat(p[f].reshape(N_SENSORS, 1), 3, axis=1) for f in range(N_FINGERS)]
            out.append(side_by_side(scene, heat_panel(fingers, vmax, scene.shape[0])))
        return out


def hold_video(path: str | Path, spec: RecordingSpec | ClosedLoopSpec, size=(320, 240)):
    """An MP4 of one hold trial (colour: 0 .. the trial's highest barometer value); returns
    the path and the trial's result."""
    every = max(1, int(round(1.0 / (VIDEO_FPS * CONTROL_DT_S))))
    rec = _Recorder(every, size)
    try:
        result = run_trial(spec, watch=rec)
    finally:
        if rec.scene is not None:
            rec.scene.close()
    return write_mp4(path, rec.images(), fps=1.0 / (every * CONTROL_DT_S)), result


def write_hold_videos(run_dir: str | Path, specs: list[ClosedLoopSpec]) -> list[Path]:
    """``videos/<method>.mp4`` of the first trial of every method among ``specs``."""
    first: dict[str, ClosedLoopSpec] = {}
    for spec in specs:
        first.setdefault(spec.method, spec)
    out = Path(run_dir) / "videos"
    return [hold_video(out / f"{m.replace('/', '_')}.mp4", s)[0] for m, s in first.items()]
