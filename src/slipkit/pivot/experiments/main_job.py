"""The main job of paper 000: collect demonstrations, train the model, evaluate the
controller and its baselines, run the transport task, and write a report."""

from __future__ import annotations

import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from slipkit.core.config import param, to_dict, validate
from slipkit.core.runs import make_run_dir, write_json, write_text

__all__ = ["MainJobConfig", "run_main_job", "bundled_object_set"]


@dataclass(frozen=True)
class MainJobConfig:
    """Sizes of the main job (``quick`` shrinks them to about a minute)."""

    episodes: int = param(100, ge=6, le=100000, doc="Demonstrations (the paper: 100).")
    trials_per_target: int = param(
        20, ge=1, le=10000, doc="Evaluation trials per target and object set."
    )
    calibration_trials: int = param(
        100, ge=4, le=10000, doc="Look-ahead calibration trials (each pass)."
    )
    transport_trials: int = param(30, ge=1, le=10000, doc="Transport trials.")
    label: str = param("accel_angle", choices=("accel_angle", "true_angle"), doc="Training labels.")
    seed: int = param(0, ge=0, doc="Seed of everything.")

    def __post_init__(self) -> None:
        validate(self)

    @classmethod
    def quick(cls) -> MainJobConfig:
        return cls(episodes=30, trials_per_target=4, calibration_trials=16, transport_trials=8)


def bundled_object_set(name: str) -> list:
    from slipkit.pivot.objects import load_object_set

    with resources.as_file(resources.files("slipkit.pivot") / "bundled" / f"{name}.yaml") as path:
        return load_object_set(path)


def run_main_job(out_root, job: MainJobConfig, executor_cfg=None, progress=print) -> Path:
    from slipkit.pivot.data.dataset import DatasetConfig
    from slipkit.pivot.experiments.demonstrations import DemoConfig, collect
    from slipkit.pivot.experiments.evaluation import (
        PivotEvalConfig,
        TransportConfig,
        evaluate_pivot,
        evaluate_transport,
    )
    from slipkit.pivot.experiments.predictive import train_pipeline
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig
    from slipkit.pivot.world import PivotWorldConfig

    t0 = time.perf_counter()
    run = make_run_dir(out_root, "demo")
    world_cfg = PivotWorldConfig()
    demo_cfg = DemoConfig(episodes=job.episodes, seed=job.seed)
    dataset_cfg = DatasetConfig(label=job.label, seed=job.seed)
    model_cfg, train_cfg = ModelConfig(), TrainConfig(seed=job.seed)
    eval_cfg = PivotEvalConfig(
        trials_per_target=job.trials_per_target,
        calibration_trials=job.calibration_trials,
        seed=job.seed,
    )
    transport_cfg = TransportConfig(trials=job.transport_trials, seed=job.seed)
    object_sets = {
        "in_range": bundled_object_set("pivot_in_range"),
        "out_of_range": bundled_object_set("pivot_out_of_range"),
    }
    write_json(
        run / "config.json",
        {
            "job": to_dict(job),
            "world": to_dict(world_cfg),
            "demonstrations": to_dict(demo_cfg),
            "dataset": to_dict(dataset_cfg),
            "model": to_dict(model_cfg),
            "train": to_dict(train_cfg),
            "evaluation": to_dict(eval_cfg),
            "transport": to_dict(transport_cfg),
            "object_sets": {k: [to_dict(o) for o in v] for k, v in object_sets.items()},
            "executor": to_dict(executor_cfg) if executor_cfg else None,
        },
    )
    timings = {}
    progress(f"[demo] 1/4 collecting {job.episodes} demonstrations")
    t = time.perf_counter()
    collect(world_cfg, demo_cfg, run / "dataset", executor_cfg, progress=progress)
    timings["collect_s"] = time.perf_counter() - t
    progress("[demo] 2/4 training the deep predictive model")
    t = time.perf_counter()
    metrics = train_pipeline(
        run / "dataset", run / "model", dataset_cfg, model_cfg, train_cfg, progress=progress
    )
    timings["train_s"] = time.perf_counter() - t
    model_path = run / "model" / "model.onnx"
    progress("[demo] 3/4 evaluating the controller and the baselines")
    t = time.perf_counter()
    pivot = evaluate_pivot(
        world_cfg,
        eval_cfg,
        model_path,
        run / "dataset",
        object_sets,
        run / "evaluation",
        executor_cfg,
        progress=progress,
    )
    timings["evaluate_s"] = time.perf_counter() - t
    progress("[demo] 4/4 the dynamic transport task")
    t = time.perf_counter()
    from slipkit.pivot.control.controllers import LookaheadFit

    fit = LookaheadFit.from_dict(pivot["lookahead_fit"])
    transport = evaluate_transport(
        world_cfg,
        transport_cfg,
        eval_cfg,
        model_path,
        fit,
        object_sets["in_range"],
        run / "transport",
        executor_cfg,
        progress=progress,
    )
    timings["transport_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - t0
    write_json(run / "timings.json", timings)
    report = _report(job, metrics, pivot, transport, timings, run)
    write_text(run / "report.md", report)
    progress(f"[demo] done in {timings['total_s']:.0f} s; report: {run / 'report.md'}")
    return run


def _report(job, metrics, pivot, transport, timings, run: Path) -> str:
    from slipkit.pivot.experiments.evaluation import format_pivot_table

    horizon = (run / "model" / "horizon_errors.txt").read_text()
    fit = pivot["lookahead_fit"]
    inr = pivot["sets"]["in_range"]
    ad, fx = inr["model_adaptive_lookahead"]["overall"], inr["model_fixed_lookahead"]["overall"]
    co = inr["model_corrective"]["overall"]
    out = pivot["sets"].get("out_of_range", {})
    co_out = out["model_corrective"]["overall"] if "model_corrective" in out else None
    ad_out = out["model_adaptive_lookahead"]["overall"] if out else None
    ccfg = pivot.get("corrective", {})
    return f"""# slipkit main job: active slip control with a deep predictive model (paper 000)

Simulated Robotiq 2F-85-class gripper with two 4x7 tactile pads and dynamic sensors, bar
pivoting under gravity. Everything below was produced by this run (`config.json` repeats it).
Wall time: {timings["total_s"]:.0f} s (collect {timings["collect_s"]:.0f} s, train {timings["train_s"]:.0f} s,
evaluate {timings["evaluate_s"]:.0f} s, transport {timings["transport_s"]:.0f} s).

## Headline, next to the paper

| | paper (real UR5 + Robotiq) | slipkit, fixed look-ahead (paper's controller) | slipkit, adaptive look-ahead | slipkit, corrective (two-stage, beyond the paper) |
|---|---|---|---|---|
| within +-10 deg | 80% | {fx["within_10_deg"]:.0%} | {ad["within_10_deg"]:.0%} | {co["within_10_deg"]:.0%} |
| within +-5 deg | 50% | {fx["within_5_deg"]:.0%} | {ad["within_5_deg"]:.0%} | {co["within_5_deg"]:.0%} |
| opening to rest (median, s) | - | {fx["median_open_to_rest_s"]:.2f} | {ad["median_open_to_rest_s"]:.2f} | {co["median_open_to_rest_s"]:.2f} |
| transport task success | 70% | - | {transport["success_rate"]:.0%} | - |

Objects inside the training range, {ad["trials"]} trials per method over five targets, with
randomised opening, command latency (5-20 ms), sensing delay (1-2 steps), noise and start angle.

## 1. Demonstrations and the model

{job.episodes} demonstrations (the paper's protocol), {sum(metrics["samples"].values())} samples;
70/20/10 split by whole demonstrations; labels: {job.label}. Test RMSE per horizon step
against the two touch-only baselines:

```
{horizon}
```

![per-horizon error](model/horizon_errors.png)
![predictions](model/predictions.png)

## 2. Stopping at a target angle

Look-ahead calibrated from trials: adaptive = {fit["intercept_steps"]:.2f} steps
+ {fit["slope_steps_per_deg_s"] * 100:.2f} steps per 100 deg/s of predicted speed
+ {fit["delay_steps_per_s"] * 0.01:.2f} steps per 10 ms of the loop delay the controller
measures online (opening command -> pressure drop) + a correction per target interpolated in
{", ".join(f"{t:.0f} deg: {k:+.1f}" for t, k in zip(fit["shift_targets_deg"], fit["shift_steps"], strict=True))} steps;
fixed = {fit["fixed_steps"]:.2f} steps.
{format_pivot_table(pivot)}

![final error histograms](evaluation/final_error_histograms.png)
![angle traces](evaluation/angle_traces.png)
![error vs target](evaluation/error_vs_target.png)

### The corrective controller (beyond the paper)

Stage 1 is the adaptive look-ahead aimed short of the target by the larger of
{ccfg.get("margin_deg", float("nan")):g} deg and {ccfg.get("margin_steps", float("nan")):g} control periods at the
predicted speed. Once touch says the bar rests, the touch estimate of the resting angle
(never the simulator's) decides: more than {ccfg.get("tolerance_deg", float("nan")):g} deg short of the target, it
opens again gently (the grip that let stage 1 slip, scaled by the gravity torque
sin(rest) / sin(start), then one count looser per {ccfg.get("step_s", float("nan")):g} s while touch sees no turn) and
re-closes when estimate + touch speed x lead reaches the target (lead
{ccfg.get("lead_s", float("nan")):g} s x max(sin(angle), 0.3), updated from each correction); at most
{ccfg.get("max_corrections", "?")} corrections, none after an overshoot. In range: {co["within_5_deg"]:.0%} within
+-5 deg, {co["within_10_deg"]:.0%} within +-10 deg, {co["mean_corrections"]:.2f} corrections per trial on average
({co["corrected_share"]:.0%} of trials corrected), {co["drops"]} drops, median {co["median_open_to_rest_s"]:.2f} s from
the opening to rest (adaptive: {ad["median_open_to_rest_s"]:.2f} s).
{"" if co_out is None else f"Out of range: {co_out['within_5_deg']:.0%} / {co_out['within_10_deg']:.0%} within +-5 / +-10 deg (adaptive: {ad_out['within_5_deg']:.0%} / {ad_out['within_10_deg']:.0%}), {co_out['drops']} drops."}

## 3. Dynamic transport

The arm carries the bar {transport["config"]["distance_m"][0]:g}-{transport["config"]["distance_m"][1]:g} m
with {transport["config"]["accel_m_s2"][0]:g}-{transport["config"]["accel_m_s2"][1]:g} m/s^2 while it slips
from near vertical (10 deg) to horizontal; success = within +-{transport["config"]["success_tol_deg"]:g} deg of
90 deg and not dropped: **{transport["success_rate"]:.0%}** of {transport["trials"]} (paper: 70%);
median |error| {transport["median_abs_error_deg"]:.1f} deg, drops {transport["drops"]}.
"""
