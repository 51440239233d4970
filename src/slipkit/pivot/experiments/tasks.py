"""The runnable tasks of paper 000, registered with :func:`slipkit.core.registry.task`.

=========  ===========  ==========================  ===========================================
command    task         config                      what it runs
=========  ===========  ==========================  ===========================================
demo       pivot        :class:`MainJobConfig`      collect, train, evaluate, transport, report
slip       pivot        :class:`SlipTaskConfig`     the scripted slip and its plot
collect    pivot        :class:`CollectTaskConfig`  demonstrations into a dataset (resumable)
train      pivot        :class:`TrainTaskConfig`    the deep predictive model
search     pivot        :class:`SearchTaskConfig`   the grid search over network structures
evaluate   pivot        :class:`PivotTaskConfig`    every controller at target angles
evaluate   transport    :class:`TransportTaskConfig` the dynamic transport task
=========  ===========  ==========================  ===========================================

Every config holds everything its run depends on (world, sub-configs, objects inline, file
paths as strings), so the run's ``config.json`` fed back with ``--config`` repeats the run;
``quick()`` gives the ``--quick`` preset. Runners take ``(cfg, run_dir, executor_config)``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.executor import ExecutorConfig, make_executor
from slipkit.core.registry import declare_robot, task
from slipkit.core.render import check_rerun_file
from slipkit.core.runs import read_run_config, write_json
from slipkit.pivot.data.dataset import DatasetConfig
from slipkit.pivot.distribution import sample as sample_objects
from slipkit.pivot.experiments.demonstrations import DemoConfig, collect
from slipkit.pivot.experiments.episode import EndRules
from slipkit.pivot.experiments.evaluation import (
    CALIBRATION_OBJECTS,
    PivotEvalConfig,
    TransportConfig,
    UnseenConfig,
    calibrate,
    carried_objects,
    draw_specs,
    evaluate_pivot,
    evaluate_transport,
    unseen_tasks,
)
from slipkit.pivot.experiments.main_job import MainJobConfig, run_main_job
from slipkit.pivot.experiments.media import run_trial_row, view_run_trial
from slipkit.pivot.experiments.predictive import (
    SearchConfig,
    load_model_config,
    search_pipeline,
    train_pipeline,
)
from slipkit.pivot.experiments.scripted_slip import ScriptedSlipConfig, run_scripted_slip
from slipkit.pivot.model.dpm import ModelConfig, TrainConfig
from slipkit.pivot.objects import (
    ObjectSet,
    ObjectSpec,
    bundled_sets,
    load_object_set,
)
from slipkit.pivot.world import PivotWorld, PivotWorldConfig

__all__ = [
    "SlipTaskConfig",
    "CollectTaskConfig",
    "TrainTaskConfig",
    "SearchTaskConfig",
    "PivotTaskConfig",
    "TransportTaskConfig",
    "check_model_and_data",
]

DEFAULT_DATASET = "data/pivot-demos"

declare_robot(
    "pivot",
    object_spec=ObjectSpec,
    world_config=PivotWorldConfig,
    sample_objects=lambda n, seed: sample_objects(n, seed),
)


def check_model_and_data(model: str, data: str | None) -> None:
    if not model or not Path(model).is_file():
        raise ConfigError(
            "--model: give a model.onnx (slipkit collect && slipkit train, or slipkit demo)"
        )
    if data is not None and not (Path(data) / "meta" / "info.json").is_file():
        raise ConfigError(f"--data {data!r}: not a dataset (slipkit collect)")


def _check_dataset_config(dataset: DatasetConfig) -> None:
    n = dataset.label_median_frames
    if n and n % 2 == 0:
        raise ConfigError(
            f"dataset.label_median_frames = {n} must be odd (a centred median) or 0 (raw labels)"
        )


class _NeedsModel:
    """A task that runs a trained model on a dataset's demonstrations."""

    model: str
    data: str

    def check(self) -> None:
        """Before the run (and before its folder is made): the model and the dataset exist."""
        check_model_and_data(self.model, self.data)


# ----------------------------------------------------------------------------- demo
def _demo_seed(cfg: MainJobConfig, seed: int) -> MainJobConfig:
    """Seed of everything (demonstrations, split, training, trials)."""
    return cfg.with_seed(seed)


@task(
    "pivot",
    config=MainJobConfig,
    command="demo",
    help="the main job: collect, train, evaluate, transport, report",
    flags={"seed": _demo_seed},
)
def run_demo(cfg: MainJobConfig, run_dir: Path, executor: ExecutorConfig | None = None) -> None:
    run_main_job(cfg, run_dir, executor)


# ----------------------------------------------------------------------------- slip
@dataclass(frozen=True)
class SlipTaskConfig:
    """The scripted slip: the world and the protocol."""

    world: PivotWorldConfig = param(PivotWorldConfig(), doc="The simulated robot and object.")
    protocol: ScriptedSlipConfig = param(ScriptedSlipConfig(), doc="The scripted protocol.")

    def __post_init__(self) -> None:
        validate(self)


@task(
    "pivot",
    config=SlipTaskConfig,
    command="slip",
    help="hold, open slightly, re-close at a chosen angle",
    flags={
        "target_deg": "protocol.target_deg",
        "open_force_n": "protocol.open_force_n",
        "seed": "protocol.seed",
        "object": "world.object",
    },
)
def run_slip(cfg: SlipTaskConfig, run_dir: Path, executor: ExecutorConfig | None = None) -> None:
    from slipkit.pivot.plots import plot_slip_trace  # matplotlib: slow to import

    p = cfg.protocol
    t0 = time.perf_counter()
    print(
        f"[slipkit] scripted slip: hold, open to {p.open_force_n:g} N, "
        f"re-close at {p.target_deg:g} deg (from touch) ...",
        flush=True,
    )
    trace = run_scripted_slip(PivotWorld(cfg.world), p)
    s = trace.summary()
    s["wall_time_s"] = time.perf_counter() - t0
    write_json(run_dir / "summary.json", s)
    png = plot_slip_trace(
        trace, run_dir / "slip_trace.png", title=f"scripted slip to {p.target_deg:g} deg"
    )
    print(
        f"  opened at {s['open_time_s']:.2f} s, re-close commanded at "
        f"{s['close_command_time_s']:.2f} s at {s['angle_at_close_command_deg']:.1f} deg"
    )
    print(
        f"  final angle {s['final_angle_deg']:.1f} deg (turned "
        f"{s['turn_after_close_command_deg']:.1f} deg after the command, at rest after "
        f"{s['time_to_rest_after_close_s'] * 1e3:.0f} ms); linear slip "
        f"{s['max_linear_slip_mm']:.1f} mm; dropped: {s['dropped']}"
    )
    print(f"  touch estimate at the end is off by {s['tactile_angle_error_final_deg']:+.1f} deg")
    print(f"  plot: {png}")


# ----------------------------------------------------------------------------- collect
@dataclass(frozen=True)
class CollectTaskConfig:
    """Demonstrations: the world (its object is the base of the drawn objects) and the protocol."""

    world: PivotWorldConfig = param(PivotWorldConfig(), doc="The simulated robot and object.")
    demonstrations: DemoConfig = param(DemoConfig(), doc="The demonstration protocol.")
    out: str = param(DEFAULT_DATASET, doc="Dataset folder (LeRobot v3; resumable).")

    def __post_init__(self) -> None:
        validate(self)

    def quick(self) -> CollectTaskConfig:
        return dataclasses.replace(
            self, demonstrations=dataclasses.replace(self.demonstrations, episodes=30)
        )


@task(
    "pivot",
    config=CollectTaskConfig,
    command="collect",
    help="record demonstrations into a LeRobot v3 dataset (resumable)",
    flags={
        "episodes": "demonstrations.episodes",
        "seed": "demonstrations.seed",
        "object": "world.object",
        "objects": "demonstrations.objects",
        "n_objects": "demonstrations.n_objects",
        "object_seed": "demonstrations.object_seed",
    },
    output_field="out",
)
def run_collect(
    cfg: CollectTaskConfig, run_dir: Path, executor: ExecutorConfig | None = None
) -> None:
    collect(cfg.world, cfg.demonstrations, run_dir, executor)


# ----------------------------------------------------------------------------- train
@dataclass(frozen=True)
class TrainTaskConfig:
    """Training the deep predictive model on a dataset."""

    data: str = param(DEFAULT_DATASET, doc="Dataset folder (slipkit collect).")
    dataset: DatasetConfig = param(DatasetConfig(), doc="Samples, labels and splits.")
    model: ModelConfig = param(ModelConfig(), doc="The network.")
    train: TrainConfig = param(TrainConfig(), doc="Training.")
    compare_splits: bool = param(True, doc="Also train on the paper's leaky random split.")

    def __post_init__(self) -> None:
        validate(self)
        _check_dataset_config(self.dataset)


def _train_seed(cfg: TrainTaskConfig, seed: int) -> TrainTaskConfig:
    """Split and training seed."""
    r = dataclasses.replace
    return r(cfg, dataset=r(cfg.dataset, seed=seed), train=r(cfg.train, seed=seed))


def _model_config(cfg: TrainTaskConfig, path: str) -> TrainTaskConfig:
    """A best_model_config.json from slipkit search."""
    return dataclasses.replace(cfg, model=load_model_config(path))


@task(
    "pivot",
    config=TrainTaskConfig,
    command="train",
    help="train the deep predictive model, export it, evaluate it",
    flags={
        "data": "data",
        "label": "dataset.label",
        "seed": _train_seed,
        "split": "dataset.split",
        "label_median_frames": "dataset.label_median_frames",
        "hidden": "model.hidden",
        "activation": "model.activation",
        "architecture": "model.architecture",
        "context_frames": "model.context_frames",
        "model_config": _model_config,
        "max_epochs": "train.max_epochs",
        "compare_splits": "compare_splits",
    },
)
def run_train(cfg: TrainTaskConfig, run_dir: Path, executor: ExecutorConfig | None = None) -> None:
    train_pipeline(
        cfg.data, run_dir, cfg.dataset, cfg.model, cfg.train,
        compare_splits=cfg.compare_splits, write_config=False,
    )  # fmt: skip


# ----------------------------------------------------------------------------- search
@dataclass(frozen=True)
class SearchTaskConfig:
    """The grid search over network structures."""

    data: str = param(DEFAULT_DATASET, doc="Dataset folder (slipkit collect).")
    search: SearchConfig = param(SearchConfig(), doc="The structure grid.")
    dataset: DatasetConfig = param(DatasetConfig(), doc="Samples, labels and splits.")

    def __post_init__(self) -> None:
        validate(self)
        _check_dataset_config(self.dataset)


@task(
    "pivot",
    config=SearchTaskConfig,
    command="search",
    help="grid search over the network structure",
    flags={
        "data": "data",
        "label": "dataset.label",
        "seed": "dataset.seed",
        "depths": "search.depths",
        "widths": "search.widths",
        "activations": "search.activations",
        "max_epochs": "search.max_epochs",
    },
)
def run_search(
    cfg: SearchTaskConfig, run_dir: Path, executor: ExecutorConfig | None = None
) -> None:
    search_pipeline(
        cfg.data, run_dir, cfg.search, cfg.dataset, executor_cfg=executor, write_config=False
    )


def view_pivot_trial(run, trial: int, show: bool = True):
    """``slipkit view RUN_DIR --trial N`` for a pivot evaluation: trial N of trials.jsonl
    replayed (its draw regenerated from the run's config.json: the bundled sets' or the
    unseen benchmark's)."""
    cfg = read_run_config(run, PivotTaskConfig)
    specs = []
    for salt, obj_set in enumerate(cfg.object_sets, start=10):
        n = cfg.evaluation.trials_per_target
        specs += draw_specs(
            cfg.evaluation, obj_set.objects, obj_set.name, n, cfg.evaluation.targets_deg, salt
        )
    rules = EndRules(rest_s=cfg.evaluation.rest_s)
    world = cfg.world
    row = run_trial_row(run, trial)
    if str(row.get("object_set", "")).startswith("unseen"):
        # the unseen benchmark's draws, each with its condition's world (noise x scale)
        unseen, _ = unseen_tasks(cfg.world, cfg.evaluation, cfg.unseen, (), "", rules)
        for world_u, spec_u, *_ in unseen:
            if spec_u.seed == row["seed"] and spec_u.object_set == row["object_set"]:
                world, specs = world_u, [spec_u]
    return view_run_trial(run, trial, specs, world, cfg.model, rules, show=show)


def _check_rerun(path: str) -> None:
    """``--rerun FILE.rrd``: a writable place, and the optional rerun-sdk installed."""
    check_rerun_file(path)


# ----------------------------------------------------------------------------- evaluate
@dataclass(frozen=True)
class PivotTaskConfig(_NeedsModel):
    """Every controller at the target angles, per object set, after the calibration."""

    world: PivotWorldConfig = param(PivotWorldConfig(), doc="The simulated robot.")
    evaluation: PivotEvalConfig = param(PivotEvalConfig(), doc="Trials and their draws.")
    model: str = param("", doc="model.onnx (slipkit train or slipkit demo).")
    data: str = param(DEFAULT_DATASET, doc="Demonstrations dataset (the open-loop baseline).")
    object_sets: tuple[ObjectSet, ...] = param(
        bundled_sets(), doc="Object sets evaluated at the targets."
    )
    unseen: UnseenConfig = param(
        UnseenConfig(), doc="The unseen-object benchmark (objects: 0 = none)."
    )
    calibration_objects: tuple[ObjectSpec, ...] = param(
        CALIBRATION_OBJECTS,
        doc="Objects of the look-ahead calibration (default: 40 drawn from the object "
        "distribution with training seed 1; never the evaluated objects).",
    )

    def __post_init__(self) -> None:
        validate(self)

    def quick(self) -> PivotTaskConfig:
        ev = dataclasses.replace(self.evaluation, trials_per_target=4, calibration_trials=16)
        unseen = dataclasses.replace(self.unseen, objects=min(self.unseen.objects, 2))
        return dataclasses.replace(self, evaluation=ev, unseen=unseen)

    def check(self) -> None:
        """Before the run: the model, the dataset and the Rerun file's folder."""
        super().check()
        _check_rerun(self.evaluation.rerun)


def _objects(cfg: PivotTaskConfig, path: str) -> PivotTaskConfig:
    """Object set file (YAML/JSON) to evaluate at the targets, instead of the bundled sets
    and the unseen-object benchmark."""
    objects = tuple(load_object_set(path))
    return dataclasses.replace(
        cfg,
        object_sets=(ObjectSet(Path(path).stem, objects),),
        unseen=dataclasses.replace(cfg.unseen, objects=0),
    )


def _videos(cfg: PivotTaskConfig, value: bool) -> PivotTaskConfig:
    """Trial videos (--no-videos: none; how many per method: evaluation.videos in --config)."""
    if value:
        return cfg
    return dataclasses.replace(cfg, evaluation=dataclasses.replace(cfg.evaluation, videos=0))


@task(
    "pivot",
    config=PivotTaskConfig,
    help="stop the bar at target angles: every controller on the same trials",
    resumable=True,
    flags={
        "trials": "evaluation.trials_per_target",
        "targets": "evaluation.targets_deg",
        "objects": _objects,
        "unseen_objects": "unseen.objects",
        "calibration_objects": "calibration_objects",
        "seed": "evaluation.seed",
        "model": "model",
        "data": "data",
        "videos": _videos,
        "rerun": "evaluation.rerun",
    },
    viewer=lambda run, trial, show=True: view_pivot_trial(run, trial, show),
)
def run_pivot(cfg: PivotTaskConfig, run_dir: Path, executor: ExecutorConfig | None = None) -> None:
    check_model_and_data(cfg.model, cfg.data)
    evaluate_pivot(
        cfg.world, cfg.evaluation, cfg.model, cfg.data, cfg.object_sets, run_dir, executor,
        calibration_objects=cfg.calibration_objects, unseen=cfg.unseen,
    )  # fmt: skip


@dataclass(frozen=True)
class TransportTaskConfig(_NeedsModel):
    """The transport task, after the look-ahead calibration: by default on the unseen
    objects the demo carries (``unseen``'s draw, those the closed gripper holds at 90 deg)."""

    world: PivotWorldConfig = param(PivotWorldConfig(), doc="The simulated robot.")
    transport: TransportConfig = param(TransportConfig(), doc="The transport trials.")
    calibration: PivotEvalConfig = param(
        PivotEvalConfig(), doc="Trial draws of the calibration (and the transport's draws)."
    )
    model: str = param("", doc="model.onnx (slipkit train or slipkit demo).")
    data: str = param(DEFAULT_DATASET, doc="Demonstrations dataset (checked, not used).")
    objects: tuple[ObjectSpec, ...] = param(
        (),
        doc="Carried objects (empty: the unseen draw's that the closed gripper holds at 90 deg).",
    )
    unseen: UnseenConfig = param(
        UnseenConfig(),
        doc="The unseen draw carried when ``objects`` is empty (its objects and seed only).",
    )
    calibration_objects: tuple[ObjectSpec, ...] = param(
        CALIBRATION_OBJECTS,
        doc="Objects of the look-ahead calibration (default: 40 drawn from the object "
        "distribution with training seed 1).",
    )

    def __post_init__(self) -> None:
        validate(self)
        if not self.objects and not self.carried():
            raise ConfigError(
                "objects: none given and unseen.objects draws none the closed gripper holds "
                "at 90 deg: give objects or unseen.objects >= 1"
            )

    def carried(self) -> tuple[ObjectSpec, ...]:
        """The carried objects: ``objects``, or the unseen draw's holdable ones."""
        if self.objects:
            return self.objects
        if self.unseen.objects == 0:
            return ()
        return carried_objects(self.world, self.unseen)

    def quick(self) -> TransportTaskConfig:
        r = dataclasses.replace
        return r(
            self,
            transport=r(self.transport, trials=8),
            calibration=r(self.calibration, calibration_trials=16),
        )


def _transport_seed(cfg: TransportTaskConfig, seed: int) -> TransportTaskConfig:
    """Seed of the calibration and the transport trials."""
    r = dataclasses.replace
    return r(cfg, transport=r(cfg.transport, seed=seed), calibration=r(cfg.calibration, seed=seed))


@task(
    "transport",
    config=TransportTaskConfig,
    help="carry the bar while it slips from vertical to horizontal",
    resumable=True,
    flags={
        "trials": "transport.trials",
        "objects": "objects",
        "unseen_objects": "unseen.objects",
        "calibration_objects": "calibration_objects",
        "seed": _transport_seed,
        "model": "model",
        "data": "data",
    },
)
def run_transport(
    cfg: TransportTaskConfig, run_dir: Path, executor: ExecutorConfig | None = None
) -> None:
    check_model_and_data(cfg.model, cfg.data)
    with make_executor(executor) as ex:
        fit = calibrate(
            cfg.world, cfg.calibration, cfg.calibration_objects, cfg.model, ex, run_dir=run_dir
        )
    evaluate_transport(
        cfg.world, cfg.transport, cfg.calibration, cfg.model, fit, cfg.carried(), run_dir, executor
    )
