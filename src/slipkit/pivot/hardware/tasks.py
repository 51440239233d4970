"""``slipkit run --hardware hw.yaml`` and ``slipkit collect --hardware hw.yaml``.

Both run the simulation's episode runner (:func:`~slipkit.pivot.experiments.episode.run_episode`)
on the :class:`~.backend.HardwarePivot` of ``hw.yaml``, behind the same safety supervisor
(with the control period as the controller's deadline), and record every frame into the
pivot's LeRobot dataset (:mod:`.recording`). ``run``: trials of a controller (a model
controller with ``--model model.onnx``) stopping the object at ``--target``; the run folder
holds ``trials.jsonl`` (each trial's result, loop timing and link events) and ``dataset/``.
``import-bags --task pivot``: recorded ROS bags into the same dataset (:mod:`.recording`).
``collect``: the paper's demonstrations (hold, open slightly, let the object pivot, the
recording ends past the end angle or at rest), a human or scripted reset between them,
into ``--out``, a dataset ``slipkit train`` reads.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.bags import BagImportConfig
from slipkit.core.config import ConfigError, param, to_dict, validate
from slipkit.core.executor import ExecutorConfig
from slipkit.core.registry import task
from slipkit.core.runs import dumps, write_json, write_text
from slipkit.core.supervisor import SupervisorConfig
from slipkit.pivot.control.baselines import ReactiveClose
from slipkit.pivot.control.lookahead import FixedLookahead
from slipkit.pivot.control.supervisor import PivotGuardConfig
from slipkit.pivot.data.lerobot import Stager, finalize
from slipkit.pivot.experiments.demonstrations import TASK, DemoConfig, Demonstrator
from slipkit.pivot.experiments.episode import START_DEG, EndRules, TrialSpec, run_episode
from slipkit.pivot.hardware.backend import HardwarePivot
from slipkit.pivot.hardware.config import load_hardware, open_hardware
from slipkit.pivot.hardware.recording import EXAMPLE_BAG_MAPPING, LABELS_NOTE, import_bags
from slipkit.pivot.hardware.robotiq import LinkError
from slipkit.pivot.hardware.ur import ArmFault

__all__ = [
    "HardwareRunConfig",
    "HardwareCollectConfig",
    "run_hardware",
    "collect_hardware",
    "import_pivot_bags",
]

_CONTROLLERS = ("model_fixed_lookahead", "reactive")


@dataclass(frozen=True)
class HardwareRunConfig:
    """Trials on the hardware of ``hardware`` (hw.yaml)."""

    hardware: str = param(
        "hw.yaml", doc="The hardware file (example: slipkit/pivot/hardware/hw.yaml)."
    )
    model: str = param("", doc="The predictive model (model.onnx) of the model controller.")
    controller: str = param("model_fixed_lookahead", choices=_CONTROLLERS, doc="The controller.")
    lookahead_steps: float = param(5.0, ge=0.0, le=20.0, doc="The model controller's look-ahead.")
    target_deg: float = param(90.0, unit="deg", ge=20.0, le=170.0, doc="Where to stop the object.")
    open_force_n: float = param(
        1.5, unit="N", gt=0.0, le=20.0, doc="The slight opening, from touch (touch_opening)."
    )
    trials: int = param(1, ge=1, le=1000, doc="Trials, each after a reset.")
    seed: int = param(0, ge=0, doc="Trial seeds (the emulator's world draws).")
    deadline_s: float = param(
        0.01,
        unit="s",
        ge=0.0,
        le=1.0,
        doc="A controller step slower than this is a fault (the supervisor closes); 0 = none.",
    )

    def __post_init__(self) -> None:
        validate(self)

    def check(self) -> None:
        load_hardware(self.hardware)
        if self.controller.startswith("model_") and not Path(self.model).is_file():
            raise ConfigError(
                f"--model {self.model!r}: the {self.controller} controller needs a model.onnx"
            )


def _open(hw):
    """The backend of hw.yaml; a device that does not answer is reported, not raised."""
    try:
        return open_hardware(hw)
    except (LinkError, ArmFault, OSError) as err:
        raise ConfigError(f"--hardware: {err}") from None


def _rules(deadline_s: float, **kw) -> EndRules:
    """The supervisor with ``deadline_s`` as the controller's deadline."""
    sup = PivotGuardConfig(supervisor=SupervisorConfig(deadline_s=deadline_s))
    return EndRules(supervisor=sup, **kw)


def _spec(backend: HardwarePivot, seed: int, target: float, open_force: float, **kw) -> TrialSpec:
    cfg = backend.config
    return TrialSpec(
        seed=seed,
        object=cfg.object,
        object_set="hardware",
        target_deg=target,
        open_force_n=open_force,
        command_latency_s=cfg.gripper.command_latency_s,
        sensing_delay_steps=cfg.sensing_delay_steps,
        initial_deg=START_DEG,
        **kw,
    )


class _Frames:
    """The on_frame hook: (observation, truth, closing value in force) per frame."""

    def __init__(self, backend: HardwarePivot) -> None:
        self.backend, self.frames = backend, []

    def __call__(self, obs, truth, diag) -> None:
        self.frames.append((obs, truth, self.backend.gripper.last_request.position))

    def episode(self, index: int, meta: dict) -> dict:
        from slipkit.pivot.experiments.demonstrations import _episode_arrays

        return _episode_arrays(
            self.frames, self.backend.control_dt_s, {"episode_index": index, **meta}
        )


def _finite_labels(episode: dict) -> bool:
    return bool(np.all(np.isfinite(episode["accel_angle"])))


def _controller(cfg: HardwareRunConfig):
    if cfg.controller == "reactive":
        return ReactiveClose()
    from slipkit.pivot.model.runtime import PredictiveModel

    return FixedLookahead(PredictiveModel(cfg.model), cfg.lookahead_steps)


@task(
    "hardware",
    config=HardwareRunConfig,
    command="run",
    help="trials on the real (or emulated) gripper of hw.yaml, recorded into a dataset",
    flags={
        "hardware": "hardware",
        "model": "model",
        "target": "target_deg",
        "controller": "controller",
        "trials": "trials",
        "seed": "seed",
        "deadline": "deadline_s",
    },
)
def run_hardware(cfg: HardwareRunConfig, run_dir: Path, executor: ExecutorConfig | None = None):
    hw = load_hardware(cfg.hardware)
    backend, rig = _open(hw)
    stager, rows, lost = Stager(run_dir / "dataset"), [], ""
    try:
        for k in range(cfg.trials):
            try:
                rows.append(_trial(backend, cfg, k, stager))
            except (LinkError, ArmFault) as err:  # beyond the supervisor: the run stops
                lost = f"trial {k}: {err}"
                break
    finally:
        backend.close()
        if rig is not None:
            rig.close()
    write_text(run_dir / "trials.jsonl", "".join(dumps(r) + "\n" for r in rows))
    if stager.done():
        extra = _extra(hw, None)
        finalize(run_dir / "dataset", TASK, extra, expected_episodes=len(stager.done()))
    else:
        print("[run] no labels (hardware.imu.kind: none): frames are not kept as a dataset")
    if lost:
        raise ConfigError(f"hardware: {lost}; finished trials are in {run_dir}")


def _trial(backend: HardwarePivot, cfg: HardwareRunConfig, k: int, stager: Stager) -> dict:
    """Trial ``k``: its record (result, loop timing, link events); its frames staged."""
    frames = _Frames(backend)
    spec = _spec(backend, cfg.seed + k, cfg.target_deg, cfg.open_force_n)
    result = run_episode(backend, _controller(cfg), spec, _rules(cfg.deadline_s), on_frame=frames)
    episode = frames.episode(k, {"seed": spec.seed, "fault": result.fault})
    if _finite_labels(episode):
        stager.write(episode)
    row = {"trial": k, **result.record(), "timing": backend.timing.summary()}
    row["link_log"] = backend.link_log
    print(
        f"[run] trial {k}: final {result.final_deg:.1f} deg (target {cfg.target_deg:g}), "
        f"fault {result.fault or 'none'}, loop p99 jitter {row['timing']['jitter_p99_ms']:.2f} ms",
        flush=True,
    )
    return row


def _extra(hw, demo_cfg: DemoConfig | None) -> dict:
    configs = {"world": to_dict(hw.world), "hardware": to_dict(hw)}
    configs["demonstrations"] = to_dict(demo_cfg or DemoConfig())
    return {
        "configs": json.loads(json.dumps(configs)),
        "task_description": TASK,
        "labels": LABELS_NOTE,
    }


@dataclass(frozen=True)
class HardwareCollectConfig:
    """The paper's demonstrations on the hardware of ``hardware``."""

    hardware: str = param(
        "hw.yaml", doc="The hardware file (example: slipkit/pivot/hardware/hw.yaml)."
    )
    demonstrations: DemoConfig = param(
        DemoConfig(), doc="The protocol (episodes, hold, opening range, end)."
    )
    out: str = param("data/pivot-hardware", doc="Dataset folder (LeRobot v3).")

    def __post_init__(self) -> None:
        validate(self)

    def check(self) -> None:
        load_hardware(self.hardware)


def _demonstration(backend: HardwarePivot, demo: DemoConfig, hold: int, k: int):
    """Demonstration ``k``: its episode arrays and the fault reason ("" when none). The
    opening is the touch opening of a force drawn from ``demo.open_force_n``."""
    seed = demo.seed * 1_000_000 + k
    open_force = float(np.random.default_rng(seed).uniform(*demo.open_force_n))
    n_hold = int(round(demo.hold_s / backend.control_dt_s))
    rules = _rules(
        backend.clock.period_s,
        max_steps=int(round(demo.max_s / backend.control_dt_s)) + n_hold,
        end_angle_deg=demo.end_angle_deg,
        rest_end_deg=demo.rest_end_deg,
        rest_speed_deg_s=demo.rest_speed_deg_s,
    )
    spec = _spec(backend, seed, demo.end_angle_deg, open_force)
    spec = dataclasses.replace(
        spec, initial_deg=demo.initial_rotation_deg, known_start_deg=demo.initial_rotation_deg
    )
    frames = _Frames(backend)
    result = run_episode(backend, Demonstrator(hold, n_hold), spec, rules, on_frame=frames)
    meta = {"seed": seed, "open_force_n": open_force, "fault": result.fault}
    return frames.episode(k, meta), result.fault


@task(
    "hardware",
    config=HardwareCollectConfig,
    command="collect",
    help="record the paper's demonstrations on the hardware of hw.yaml (--hardware)",
    flags={"hardware": "hardware", "episodes": "demonstrations.episodes"},
    output_field="out",
    selected_by="hardware",
)
def collect_hardware(cfg: HardwareCollectConfig, out: Path, executor: ExecutorConfig | None = None):
    hw = load_hardware(cfg.hardware)
    backend, rig = _open(hw)
    out = Path(out)
    stager = Stager(out)
    stager.clear()
    try:
        for k in range(cfg.demonstrations.episodes):
            try:
                episode, fault = _demonstration(backend, cfg.demonstrations, hw.hold_closing, k)
            except (LinkError, ArmFault) as err:
                raise ConfigError(f"hardware: demonstration {k}: {err}") from None
            if not _finite_labels(episode):
                raise ConfigError("collect --hardware needs labels: set hardware imu.kind: serial")
            stager.write(episode)
            print(
                f"[collect] demonstration {k + 1}/{cfg.demonstrations.episodes}: "
                f"{len(episode['timestamp'])} frames, last label {episode['accel_angle'][-1]:.1f} "
                f"deg{', fault ' + fault if fault else ''}",
                flush=True,
            )
    finally:
        backend.close()
        if rig is not None:
            rig.close()
    info = finalize(out, TASK, _extra(hw, cfg.demonstrations), cfg.demonstrations.episodes)
    write_json(out / "hardware.json", to_dict(hw))
    print(
        f"[collect] dataset {out}: {info['total_episodes']} demonstrations, {info['total_frames']} frames"
    )


@task(
    "pivot",
    config=BagImportConfig,
    command="import-bags",
    help="import recorded ROS bags (gripper + tactile topics) into a pivot dataset",
    flags={"bags": "bags", "mapping": "mapping"},
    output_field="out",
)
def import_pivot_bags(cfg: BagImportConfig, out: Path, executor: ExecutorConfig | None = None):
    info = import_bags(list(cfg.bags), cfg.mapping or EXAMPLE_BAG_MAPPING, out)
    print(f"[import] {out}: {info['total_episodes']} episodes, {info['total_frames']} frames")
