"""Hold trials in Rerun (rerun-sdk, ``slipkit[rerun]``): ``evaluate --task hold --rerun FILE.rrd``.

A trial is deterministic in its spec, so the recording is a replay through
:func:`~slipkit.hand.experiments.hold_trial.run_trial` with a watcher (watching changes
nothing). For the first closed-loop trial of every method, under entity ``<method>/``:
``pressure/finger<f>`` (the 9 barometers of each finger, a tensor per control period),
``motor/load/finger<f>`` and ``motor/position/finger<f>`` (what the hand measures),
``command/finger<f>`` (the commanded motor positions, when a command is sent),
``truth/slip_mm`` and ``truth/grip_n`` (the simulator's, for evaluation only), and the
``scene`` from MuJoCo's off-screen renderer at the videos' rate. Time line: ``time``
(episode seconds).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from slipkit.core.render import SceneRenderer
from slipkit.hand.experiments.hold_trial import ClosedLoopSpec, RecordingSpec, run_trial
from slipkit.hand.interface import CONTROL_DT_S, N_FINGERS, N_SENSORS

__all__ = ["HoldRerunLogger", "log_hold_rerun"]

#: scene images per second in the recording (rendering costs tens of ms a frame)
SCENE_FPS = 10.0


class HoldRerunLogger:
    """A ``run_trial`` watcher that logs every control period under ``prefix``."""

    def __init__(self, rec, prefix: str, size: tuple[int, int] = (320, 240)) -> None:
        self.rec, self.prefix, self.size = rec, prefix, size
        self.every = max(1, int(round(1.0 / (SCENE_FPS * CONTROL_DT_S))))
        self.scene: SceneRenderer | None = None
        self._k = 0

    def _scalar(self, name: str, value) -> None:
        import rerun as rr

        if value is not None and math.isfinite(float(value)):
            self.rec.log(f"{self.prefix}/{name}", rr.Scalars(float(value)))

    def __call__(self, world, frame) -> None:
        import rerun as rr

        obs, k = frame.obs, self._k
        self._k += 1
        self.rec.set_time("time", duration=float(obs.time_s))
        pressure = np.asarray(obs.pressure, float).reshape(N_FINGERS, N_SENSORS)
        for f in range(N_FINGERS):
            self.rec.log(f"{self.prefix}/pressure/finger{f}", rr.Tensor(pressure[f]))
            self._scalar(f"motor/load/finger{f}", obs.motor_load_n[f])
            self._scalar(f"motor/position/finger{f}", obs.motor_position_rad[f])
        command = frame.action.command
        targets = None if command is None else command.motor_position_rad
        if targets is not None:
            for f in range(N_FINGERS):
                self._scalar(f"command/finger{f}", targets[f])
        if frame.truth is not None:
            self._scalar("truth/slip_mm", frame.truth.slip_mm)
            self._scalar("truth/grip_n", float(np.sum(frame.truth.grip_force_n)))
        if k % self.every == 0:
            self._scene(world)

    def _scene(self, world) -> None:
        import rerun as rr

        palm = np.asarray(world.data.body("palm").xpos, float) + [0.0, 0.0, -0.08]
        if self.scene is None:
            self.scene = SceneRenderer(world.model, *self.size, lookat=palm, distance=0.45,
                                       azimuth=120.0, elevation=-15.0)  # fmt: skip
        self.scene.camera.lookat[:] = palm  # the arm moves: follow the palm
        self.rec.log(f"{self.prefix}/scene", rr.Image(self.scene.frame(world.data)))

    def close(self) -> None:
        if self.scene is not None:
            self.scene.close()
            self.scene = None


def log_hold_rerun(path: str | Path, specs: list[ClosedLoopSpec | RecordingSpec]) -> Path:
    """One Rerun recording (``path``, .rrd) of the first trial of every method in ``specs``."""
    import rerun as rr

    first: dict[str, ClosedLoopSpec | RecordingSpec] = {}
    for spec in specs:
        first.setdefault(getattr(spec, "method", "") or "recording", spec)
    rec = rr.RecordingStream("slipkit_hand")
    rec.save(str(path))
    try:
        for method, spec in first.items():
            watcher = HoldRerunLogger(rec, rr.escape_entity_path_part(method))
            try:
                run_trial(spec, watch=watcher)
            finally:
                watcher.close()
    finally:
        rec.flush()
        rec.disconnect()
    return Path(path)
