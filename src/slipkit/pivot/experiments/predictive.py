"""Train, evaluate and search the deep predictive model on a demonstrations dataset."""

from __future__ import annotations

import csv
import itertools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, from_dict, load_mapping, param, to_dict, validate
from slipkit.core.executor import make_executor
from slipkit.core.progress import progress as progress_bar
from slipkit.core.runs import write_json, write_text
from slipkit.pivot.data.dataset import DatasetConfig, build_samples, split_samples
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.model.dpm import (
    ACTIVATIONS,
    ModelConfig,
    TrainConfig,
    export_onnx,
    train_model,
)
from slipkit.pivot.model.evaluation import compare, format_table, touch_angle_estimates
from slipkit.pivot.model.runtime import PredictiveModel
from slipkit.pivot.world import PivotWorldConfig

__all__ = [
    "train_pipeline",
    "SearchConfig",
    "search_pipeline",
    "search_trial",
    "load_model_config",
]


def _load(dataset_dir, dataset_cfg: DatasetConfig, context_frames: int = 1):
    info, episodes = read_dataset(dataset_dir)  # validated; refused if incomplete
    recorded = info["slipkit"].get("configs", {}).get("world")
    try:  # the world config it was recorded with must be one this slipkit can run
        from_dict(PivotWorldConfig, recorded if isinstance(recorded, dict) else {}, "world")
    except ConfigError as err:
        raise ConfigError(
            f"{dataset_dir}: recorded world config is not valid here: {err}"
        ) from None
    demos = info["slipkit"].get("configs", {}).get("demonstrations") or {}
    if demos.get("objects") == "unseen":
        raise ConfigError(
            f"{dataset_dir}: demonstrations of unseen (evaluation) objects, object_seed "
            f"{demos.get('object_seed')}: the seed policy keeps them out of training; record a "
            "training set with --objects distribution or paper"
        )
    samples = build_samples(episodes, dataset_cfg, context_frames)
    return info, episodes, samples


def _leak_check(samples, dataset_cfg, model_cfg, train_cfg, progress) -> dict:
    """The paper's random sample split, for comparison (near-duplicate frames leak)."""
    leak_cfg = DatasetConfig(**{**to_dict(dataset_cfg), "split": "samples"})
    leak_splits = split_samples(samples, leak_cfg)
    progress("[train] the paper's random sample split, for comparison (near-duplicate frames leak)")
    leak = train_model(leak_splits["train"], leak_splits["val"], model_cfg, train_cfg)
    leak_pred = leak.predict(leak_splits["test"].x)
    test = leak_splits["test"]
    return {
        "samples_split_test_rmse_deg": np.sqrt(np.mean((leak_pred - test.y) ** 2, axis=0)).tolist(),
        "samples_split_test_rmse_vs_true_deg": np.sqrt(
            np.mean((leak_pred - test.y_true) ** 2, axis=0)
        ).tolist(),
    }


def _horizon_text(errors: dict, metrics: dict) -> str:
    table = format_table(errors, "label") + "\n\n" + format_table(errors, "true")
    if "samples_split_test_rmse_deg" in metrics:
        ep_rmse = errors["label"]["model"]["rmse_deg"]
        sm = metrics["samples_split_test_rmse_deg"]
        ep_true = errors["true"]["model"]["rmse_deg"]
        sm_true = metrics["samples_split_test_rmse_vs_true_deg"]
        table += (
            "\n\nleak check, model test RMSE averaged over the horizon (held-out episodes | random "
            f"samples as in the paper): vs label {np.mean(ep_rmse):.2f} | {np.mean(sm):.2f} deg, "
            f"vs true angle {np.mean(ep_true):.2f} | {np.mean(sm_true):.2f} deg"
        )
    return table


def _export(result, out: Path, dataset_dir, dataset_cfg, splits) -> Path:
    return export_onnx(
        result,
        out / "model.onnx",
        {
            "dataset": str(dataset_dir),
            "dataset_config": to_dict(dataset_cfg),
            "samples": {k: len(v) for k, v in splits.items()},
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        },
    )


def train_pipeline(
    dataset_dir,
    out_dir,
    dataset_cfg: DatasetConfig | None = None,
    model_cfg: ModelConfig | None = None,
    train_cfg: TrainConfig | None = None,
    compare_splits: bool = True,
    progress=print,
    write_config: bool = True,
) -> dict:
    """Train the DPM, export it, check the runtime, evaluate it against the baselines.

    Writes into ``out_dir``: ``model.onnx`` (the artifact), ``metrics.json``,
    ``horizon_errors.txt``, ``horizon_errors.png``, ``predictions.png`` and, with
    ``write_config``, ``config.json`` (the ``train`` task's CLI writes its own).
    """
    dataset_cfg = dataset_cfg or DatasetConfig()
    model_cfg = model_cfg or ModelConfig()
    train_cfg = train_cfg or TrainConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if write_config:
        write_json(
            out / "config.json",
            {
                "dataset_dir": str(dataset_dir),
                "dataset": to_dict(dataset_cfg),
                "model": to_dict(model_cfg),
                "train": to_dict(train_cfg),
            },
        )
    info, episodes, samples = _load(dataset_dir, dataset_cfg, model_cfg.frames)
    splits = split_samples(samples, dataset_cfg)
    progress(
        f"[train] {info['total_episodes']} demonstrations, {len(samples)} samples after removing labels "
        f"outside [{dataset_cfg.min_label_deg:g}, {dataset_cfg.max_label_deg:g}] deg; split by "
        f"{dataset_cfg.split}: " + ", ".join(f"{k} {len(v)}" for k, v in splits.items())
    )
    result = train_model(splits["train"], splits["val"], model_cfg, train_cfg, progress=progress)
    progress(
        f"[train] stopped after {result.epochs} epochs (best {result.best_epoch}), {result.wall_s:.1f} s"
    )
    model_path = _export(result, out, dataset_dir, dataset_cfg, splits)
    test = splits["test"]
    pred = PredictiveModel(model_path).predict(test.x)
    runtime_diff = float(np.max(np.abs(pred - result.predict(test.x))))
    initial = info["slipkit"]["configs"]["demonstrations"]["initial_rotation_deg"]
    test_eps = [e for e in episodes if e.index in set(test.episode.tolist())]
    errors = compare(pred, test, touch_angle_estimates(test_eps, initial), dataset_cfg.horizon)
    metrics = {
        "split": dataset_cfg.split,
        "label": dataset_cfg.label,
        "samples": {k: len(v) for k, v in splits.items()},
        "epochs": result.epochs,
        "best_epoch": result.best_epoch,
        "train_wall_s": result.wall_s,
        "runtime_vs_torch_max_abs_diff_deg": runtime_diff,
        "test": errors,
        "history": result.history,
    }
    if compare_splits and dataset_cfg.split == "episodes":
        metrics.update(_leak_check(samples, dataset_cfg, model_cfg, train_cfg, progress))
    write_json(out / "metrics.json", metrics)
    table = _horizon_text(errors, metrics)
    write_text(out / "horizon_errors.txt", table + "\n")
    _plot_errors(errors, out / "horizon_errors.png")
    _plot_predictions(test, pred, out / "predictions.png")
    progress(table)
    progress(f"[train] runtime (onnxruntime) vs torch: max |diff| {runtime_diff:.2e} deg")
    progress(f"[train] model: {model_path}")
    return metrics


def _plot_errors(errors: dict, path: Path) -> None:
    from slipkit.pivot.plots import plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=False)
    for ax, target in zip(axes, ("label", "true"), strict=True):
        for name, e in errors[target].items():
            steps = np.arange(1, len(e["rmse_deg"]) + 1)
            ax.plot(steps, e["rmse_deg"], marker="o", ms=3, label=name)
        ax.set_xlabel("horizon step (10 ms)")
        ax.set_ylabel("RMSE (deg)")
        ax.set_title(f"test RMSE vs {'accelerometer label' if target == 'label' else 'true angle'}")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_predictions(test, pred: np.ndarray, path: Path, n_episodes: int = 3) -> None:
    from slipkit.pivot.plots import plt

    eps = np.unique(test.episode)[:n_episodes]
    fig, axes = plt.subplots(1, len(eps), figsize=(4.2 * len(eps), 3.6), squeeze=False)
    for ax, ep in zip(axes[0], eps, strict=True):
        m = test.episode == ep
        frames, true, lab = test.frame[m], test.true_angle[m], test.label[m]
        ax.plot(frames * 0.01, true, color="k", lw=2, label="true angle")
        ax.plot(frames * 0.01, lab, color="0.6", lw=1, label="accelerometer label")
        horizon = pred.shape[1]
        for i in range(0, m.sum(), 12):
            t0 = frames[i] * 0.01
            ax.plot(t0 + 0.01 * np.arange(1, horizon + 1), pred[m][i], color="tab:orange", lw=1)
        ax.plot([], [], color="tab:orange", label="predicted next 20 steps")
        ax.set_title(f"test demonstration {ep}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("angle (deg)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@dataclass(frozen=True)
class SearchConfig:
    """The structure grid (the paper chose its network by a grid search)."""

    depths: tuple[int, ...] = param((3, 5, 7), ge=1, le=20, doc="Hidden layer counts.")
    widths: tuple[int, ...] = param(
        (64, 128, 256), ge=4, le=4096, doc="Hidden layer width (all layers)."
    )
    activations: tuple[str, ...] = param(("relu", "tanh", "elu"), doc="Activations.")
    max_epochs: int = param(150, ge=1, le=100000, doc="Epoch cap per trial.")

    def __post_init__(self) -> None:
        validate(self)
        for a in self.activations:
            if a not in ACTIVATIONS:
                raise ConfigError(
                    f"activations: {a!r} is not allowed; one of {', '.join(ACTIVATIONS)}"
                )

    def grid(self) -> list[dict]:
        return [
            {"hidden": [w] * d, "activation": a}
            for d, w, a in itertools.product(self.depths, self.widths, self.activations)
        ]


def search_trial(args: tuple) -> dict:
    """Executor task: train one structure, return its validation and test RMSE."""
    dataset_dir, dataset_cfg_d, model_cfg_d, train_cfg_d = args
    dataset_cfg = from_dict(DatasetConfig, dataset_cfg_d)
    model_cfg = from_dict(ModelConfig, model_cfg_d)
    train_cfg = from_dict(TrainConfig, train_cfg_d)
    _, _, samples = _load(dataset_dir, dataset_cfg, model_cfg.frames)
    splits = split_samples(samples, dataset_cfg)
    r = train_model(splits["train"], splits["val"], model_cfg, train_cfg)
    test_err = r.predict(splits["test"].x) - splits["test"].y
    return {
        "depth": len(model_cfg.hidden),
        "width": model_cfg.hidden[0],
        "activation": model_cfg.activation,
        "val_rmse_deg": math.sqrt(r.best_val_mse_deg2),
        "test_rmse_deg": float(np.sqrt(np.mean(test_err**2))),
        "epochs": r.epochs,
        "train_wall_s": r.wall_s,
    }


def search_pipeline(
    dataset_dir,
    out_dir,
    search_cfg: SearchConfig,
    dataset_cfg=None,
    train_cfg=None,
    executor_cfg=None,
    progress=print,
    write_config: bool = True,
) -> dict:
    """Run the grid through the executor; results.csv grows as trials finish.

    With ``write_config``, writes ``config.json`` (the ``search`` task's CLI writes its own).
    """
    dataset_cfg = dataset_cfg or DatasetConfig()
    train_cfg = train_cfg or TrainConfig(max_epochs=search_cfg.max_epochs)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    grid = search_cfg.grid()
    if write_config:
        write_json(
            out / "config.json",
            {
                "search": to_dict(search_cfg),
                "dataset": to_dict(dataset_cfg),
                "train": to_dict(train_cfg),
                "dataset_dir": str(dataset_dir),
            },
        )
    fields = [
        "depth",
        "width",
        "activation",
        "val_rmse_deg",
        "test_rmse_deg",
        "epochs",
        "train_wall_s",
    ]
    csv_path = out / "results.csv"
    with csv_path.open("w", newline="") as fh:
        csv.DictWriter(fh, fields).writeheader()
    rows = []
    tasks = [(str(dataset_dir), to_dict(dataset_cfg), g, to_dict(train_cfg)) for g in grid]
    progress(f"[search] {len(tasks)} structures (depth x width x activation)")
    t0 = time.perf_counter()
    # print: a progress bar (plain lines in logs); another callable: a message per structure
    bar = (
        progress_bar(len(tasks), "[search] structures", unit="nets") if progress is print else None
    )
    with make_executor(executor_cfg) as ex:
        for k, (_, row) in enumerate(ex.imap_unordered(search_trial, tasks), start=1):
            rows.append(row)
            with csv_path.open("a", newline="") as fh:
                csv.DictWriter(fh, fields).writerow(row)
            text = (f"depth {row['depth']} width {row['width']} {row['activation']}: "
                    f"validation RMSE {row['val_rmse_deg']:.2f} deg")  # fmt: skip
            if bar is not None:
                bar.update(1, text)
            else:
                progress(f"[search] {k}/{len(tasks)}: {text} ({time.perf_counter() - t0:.0f} s)")
    if bar is not None:
        bar.close()
    rows.sort(key=lambda r: r["val_rmse_deg"])
    best = rows[0]
    chosen = {"hidden": [best["width"]] * best["depth"], "activation": best["activation"]}
    write_json(out / "results.json", rows)
    write_json(out / "best_model_config.json", chosen)
    progress(
        f"[search] chosen by validation RMSE: {chosen} ({best['val_rmse_deg']:.2f} deg); "
        f"saved to {out / 'best_model_config.json'}"
    )
    return {"best": chosen, "rows": rows}


def load_model_config(path):
    """A ``best_model_config.json`` (or any ModelConfig mapping, JSON or YAML) as a ModelConfig."""
    return from_dict(ModelConfig, load_mapping(path))
