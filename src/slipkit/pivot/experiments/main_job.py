"""The main job of paper 000 (``slipkit demo``): collect demonstrations, train the model,
evaluate the controller and its baselines, run the transport task, and write a report.

:class:`MainJobConfig` holds every sub-config (world, demonstrations, dataset, model,
training, evaluation, transport, object sets), so the run's ``config.json`` repeats it;
:meth:`MainJobConfig.quick` is the one-minute preset. The report is rendered by
:func:`slipkit.pivot.experiments.report.main_report` from the summaries.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

from slipkit.core.config import param, validate
from slipkit.core.runs import write_json, write_text
from slipkit.pivot.data.dataset import DatasetConfig
from slipkit.pivot.experiments.demonstrations import DemoConfig, collect
from slipkit.pivot.experiments.evaluation import (
    CALIBRATION_OBJECTS,
    PivotEvalConfig,
    TransportConfig,
    UnseenConfig,
    carried_objects,
    evaluate_pivot,
    evaluate_transport,
)
from slipkit.pivot.experiments.predictive import train_pipeline
from slipkit.pivot.experiments.report import MainReportInputs, main_report
from slipkit.pivot.model.dpm import ModelConfig, TrainConfig
from slipkit.pivot.objects import ObjectSet, ObjectSpec, bundled_sets
from slipkit.pivot.world import PivotWorldConfig

__all__ = ["MainJobConfig", "run_main_job"]


@dataclass(frozen=True)
class MainJobConfig:
    """Everything the main job depends on (``quick()`` shrinks it to about a minute)."""

    world: PivotWorldConfig = param(PivotWorldConfig(), doc="The simulated robot and object.")
    demonstrations: DemoConfig = param(
        DemoConfig(objects="distribution", episodes=50, n_objects=50),
        doc="Demonstrations: 50 of 50 objects drawn from the object distribution "
        "(docs/pivot_model/learning_curve.md: diversity, not the paper's 100 of one object "
        "family, carries to unseen objects; 50 of 50 is within 10% of the best measured).",
    )
    dataset: DatasetConfig = param(DatasetConfig(), doc="Samples, labels and splits.")
    model: ModelConfig = param(ModelConfig(), doc="The network.")
    train: TrainConfig = param(TrainConfig(), doc="Training.")
    evaluation: PivotEvalConfig = param(
        PivotEvalConfig(trials_per_target=10, calibration_trials=60),
        doc="The pivot evaluation (10 trials per target on the bundled set: the unseen-object "
        "benchmark is the headline).",
    )
    transport: TransportConfig = param(TransportConfig(trials=20), doc="The transport task.")
    object_sets: tuple[ObjectSet, ...] = param(
        bundled_sets()[:1], doc="Object sets evaluated at the targets (the bundled in-range set)."
    )
    unseen: UnseenConfig = param(
        UnseenConfig(), doc="The unseen-object benchmark; its objects are also carried."
    )
    calibration_objects: tuple[ObjectSpec, ...] = param(
        CALIBRATION_OBJECTS,
        doc="Objects of the look-ahead calibration (default: 40 drawn from the object "
        "distribution with training seed 1; never the evaluated objects).",
    )

    def __post_init__(self) -> None:
        validate(self)

    def carried_objects(self) -> tuple[ObjectSpec, ...]:
        """The transport's objects: the unseen benchmark's that the closed gripper holds at
        90 deg (the validated friction law); the first bundled set without it."""
        if self.unseen.objects == 0:
            return self.object_sets[0].objects
        return carried_objects(self.world, self.unseen) or self.object_sets[0].objects

    def quick(self) -> MainJobConfig:
        """About a minute: 30 demonstrations, the first bundled set at 4 trials per target,
        8 unseen objects, 16 calibration trials."""
        return dataclasses.replace(
            self,
            object_sets=self.object_sets[:1],
            demonstrations=dataclasses.replace(
                self.demonstrations, episodes=30, n_objects=min(self.demonstrations.n_objects, 30)
            ),
            evaluation=dataclasses.replace(
                self.evaluation, trials_per_target=4, calibration_trials=16
            ),
            transport=dataclasses.replace(self.transport, trials=8),
            unseen=dataclasses.replace(self.unseen, objects=min(self.unseen.objects, 8)),
        )

    def with_seed(self, seed: int) -> MainJobConfig:
        """The same job with every seed (demonstrations, split, training, trials) set."""
        r = dataclasses.replace
        return r(
            self,
            demonstrations=r(self.demonstrations, seed=seed),
            dataset=r(self.dataset, seed=seed),
            train=r(self.train, seed=seed),
            evaluation=r(self.evaluation, seed=seed),
            transport=r(self.transport, seed=seed),
        )


def _timed(timings: dict, key: str, fn, *args, **kwargs):
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    timings[key] = time.perf_counter() - t
    return out


def run_main_job(cfg: MainJobConfig, run: Path, executor_cfg=None, progress=print) -> None:
    """Run the main job into the run folder ``run``; writes report.md and timings.json."""
    t0 = time.perf_counter()
    run = Path(run)
    timings: dict[str, float] = {}
    progress(f"[demo] 1/4 collecting {cfg.demonstrations.episodes} demonstrations")
    dataset = run / "dataset"
    _timed(
        timings,
        "collect_s",
        collect,
        cfg.world,
        cfg.demonstrations,
        dataset,
        executor_cfg,
        progress=progress,
    )
    progress("[demo] 2/4 training the deep predictive model")
    metrics = _timed(
        timings, "train_s", train_pipeline, dataset, run / "model", cfg.dataset, cfg.model,
        cfg.train, progress=progress,
    )  # fmt: skip
    model_path = run / "model" / "model.onnx"
    progress("[demo] 3/4 evaluating the controller and the baselines")
    pivot = _timed(
        timings, "evaluate_s", evaluate_pivot, cfg.world, cfg.evaluation, model_path, dataset,
        cfg.object_sets, run / "evaluation", executor_cfg,
        calibration_objects=cfg.calibration_objects, progress=progress, unseen=cfg.unseen,
    )  # fmt: skip
    progress("[demo] 4/4 the dynamic transport task")
    transport = _timed(
        timings, "transport_s", evaluate_transport, cfg.world, cfg.transport, cfg.evaluation,
        model_path, pivot.lookahead_fit, cfg.carried_objects(), run / "transport",
        executor_cfg, progress=progress,
    )  # fmt: skip
    timings["total_s"] = time.perf_counter() - t0
    write_json(run / "timings.json", timings)
    inputs = MainReportInputs(
        cfg, metrics, (run / "model" / "horizon_errors.txt").read_text(), pivot, transport, timings
    )
    write_text(run / "report.md", main_report(inputs))
    progress(f"[demo] done in {timings['total_s']:.0f} s; report: {run / 'report.md'}")
