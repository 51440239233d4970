"""Learning curve of the deep predictive model on unseen objects.

How well does the model predict the rotation of objects it was never trained on, as a
function of how many demonstrations it saw and of how many distinct objects they showed?

* Unseen objects: ``EVAL_OBJECTS`` objects of the documented distribution drawn with an
  evaluation seed (seed 10000: never used for training; ``slipkit collect --objects
  unseen``, whose datasets ``slipkit train`` refuses), ``EVAL_DEMOS_PER_OBJECT``
  demonstrations each.
* Training sets: demonstrations from the distribution (``slipkit collect --objects
  distribution``) with ``SIZES`` demonstrations of either ``FEW_OBJECTS`` objects or as
  many objects as demonstrations (one each), training object seed ``TRAIN_OBJECT_SEED``;
  and the paper's protocol (100 demonstrations of one object family, the ``paper`` row).
* Models: the paper's MLP, the frame-stack MLP and the GRU (``ModelConfig`` defaults), each
  trained on the accelerometer labels with early stopping on a 20% validation split of the
  training demonstrations (whole demonstrations), ``TRAIN`` below.
* Metric: RMSE at horizon steps 1 and 20 (10 and 200 ms ahead) against the true future
  angle, over every frame of the unseen demonstrations with a label in [0, 180] deg, with
  the torch-free runtime (ONNX); the touch-only constant-velocity extrapolation as a
  reference.

Writes ``docs/pivot_model/learning_curve.{json,md,png}`` (``--out``); datasets are cached in
``benchmarks/results/learning_curve_data`` (``--cache``; ``slipkit collect`` resumes or
reuses them). ``--quick``: a two-minute version (fewer, smaller sets) to try the script.
One core: ``OMP_NUM_THREADS=1``, the serial executor, one torch thread.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from _common import machine  # noqa: E402

SIZES = (25, 50, 100)
FEW_OBJECTS = 5
EVAL_OBJECTS = 12
EVAL_DEMOS_PER_OBJECT = 2
EVAL_SEED = 10_000
TRAIN_OBJECT_SEED = 1
ARCHITECTURES = ("mlp", "stack", "gru")
TRAIN = {"max_epochs": 100, "patience": 10}
#: a default is recommended within this share of the best step-20 RMSE
RECOMMEND_WITHIN = 0.10
HERE = Path(__file__).resolve().parent


def _datasets(quick: bool) -> list[tuple[str, dict]]:
    """(name, DemoConfig fields) of every training set, the paper's first."""
    sizes = (10, 20) if quick else SIZES
    sets = [("paper", {"episodes": 30 if quick else 100, "objects": "paper"})]
    for n in sizes:
        for n_obj in (FEW_OBJECTS, n):
            demo = {"episodes": n, "objects": "distribution", "n_objects": n_obj}
            demo["object_seed"] = TRAIN_OBJECT_SEED
            sets.append((f"{n}demos-{n_obj}objects", demo))
    return sets


def _collect(cache: Path, name: str, demo_fields: dict):
    from slipkit.core.executor import ExecutorConfig
    from slipkit.pivot.data.lerobot import read_dataset
    from slipkit.pivot.experiments.demonstrations import DemoConfig, collect
    from slipkit.pivot.world import PivotWorldConfig

    demo = DemoConfig(**demo_fields)
    out = cache / name
    collect(PivotWorldConfig(), demo, out, ExecutorConfig(kind="serial"), progress=lambda m: None)
    return read_dataset(out)[1]


def _split(samples, seed: int = 0):
    """80 / 20 by whole demonstrations."""
    eps = np.unique(samples.episode)
    np.random.default_rng(seed).shuffle(eps)
    n_val = max(1, int(round(0.2 * len(eps))))
    val = np.isin(samples.episode, eps[:n_val])
    return samples.take(~val), samples.take(val)


def _train_and_score(train_eps, eval_eps, arch: str, tmp: Path) -> dict:
    from slipkit.pivot.data.dataset import DatasetConfig, build_samples
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, export_onnx, train_model
    from slipkit.pivot.model.runtime import PredictiveModel

    model_cfg = ModelConfig(architecture=arch)
    data_cfg = DatasetConfig()
    train, val = _split(build_samples(train_eps, data_cfg, model_cfg.frames))
    t0 = time.perf_counter()
    result = train_model(train, val, model_cfg, TrainConfig(**TRAIN))
    wall = time.perf_counter() - t0
    path = export_onnx(result, tmp / f"{arch}.onnx", {})
    test = build_samples(eval_eps, data_cfg, model_cfg.frames)
    pred = PredictiveModel(path).predict(test.x)
    rmse = np.sqrt(np.mean((pred - test.y_true) ** 2, axis=0))
    return {
        "rmse_step1_deg": float(rmse[0]),
        "rmse_step20_deg": float(rmse[-1]),
        "rmse_mean_deg": float(rmse.mean()),
        "epochs": result.epochs,
        "train_samples": len(train),
        "train_wall_s": wall,
    }


def _reference(eval_eps) -> dict:
    """The touch-only constant-velocity extrapolation on the same frames."""
    from slipkit.pivot.data.dataset import DatasetConfig, build_samples
    from slipkit.pivot.model.evaluation import baseline_predictions, touch_angle_estimates

    test = build_samples(eval_eps, DatasetConfig())
    est = touch_angle_estimates(eval_eps, 10.0)
    pred = baseline_predictions(test, est, 20)["constant_velocity"]
    rmse = np.sqrt(np.mean((pred - test.y_true) ** 2, axis=0))
    return {"rmse_step1_deg": float(rmse[0]), "rmse_step20_deg": float(rmse[-1])}


def _recommend(rows: list[dict]) -> dict:
    """The best row by step-20 RMSE; the recommended default: of the distribution sets
    within RECOMMEND_WITHIN of it, the fewest demonstrations, then the shortest training
    (both are ``make demo``'s wall time)."""
    best = min(rows, key=lambda r: r["rmse_step20_deg"])
    ok = [
        r
        for r in rows
        if r["set"] != "paper"
        and r["rmse_step20_deg"] <= best["rmse_step20_deg"] * (1 + RECOMMEND_WITHIN)
    ]
    pick = min(ok, key=lambda r: (r["demonstrations"], r["train_wall_s"])) if ok else best
    return {"best": best, "recommended": pick}


def _table(rows: list[dict], reference: dict) -> str:
    lines = [
        "| training set | demonstrations | distinct objects | model | step 1 RMSE (deg) "
        "| step 20 RMSE (deg) | epochs | training (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['set']} | {r['demonstrations']} | {r['objects_label']} | {r['architecture']} "
            f"| {r['rmse_step1_deg']:.2f} | {r['rmse_step20_deg']:.2f} | {r['epochs']} "
            f"| {r['train_wall_s']:.0f} |"
        )
    lines.append(
        f"| touch only, constant velocity | - | - | - | {reference['rmse_step1_deg']:.2f} "
        f"| {reference['rmse_step20_deg']:.2f} | - | - |"
    )
    return "\n".join(lines)


def _plot(rows: list[dict], path: Path) -> None:
    from slipkit.pivot.plots import plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=False)
    for ax, key, title in zip(
        axes, ("rmse_step1_deg", "rmse_step20_deg"), ("10 ms ahead", "200 ms ahead"), strict=True
    ):
        for colour, arch in enumerate(ARCHITECTURES):
            mine = [r for r in rows if r["architecture"] == arch and r["set"] != "paper"]
            for few, style in ((True, "--"), (False, "-")):
                pts = sorted(
                    (r["demonstrations"], r[key])
                    for r in mine
                    if (r["objects"] == FEW_OBJECTS if few else r["objects"] == r["demonstrations"])
                )
                if not pts:
                    continue
                label = f"{arch}, {FEW_OBJECTS} objects" if few else f"{arch}, one object per demo"
                ax.plot(
                    *zip(*pts, strict=True),
                    style,
                    color=f"C{colour}",
                    marker="o",
                    ms=4,
                    label=label,
                )
            paper = [r[key] for r in rows if r["architecture"] == arch and r["set"] == "paper"]
            if paper:
                ax.axhline(paper[0], lw=0.9, color=f"C{colour}", ls=":")
        ax.set_xlabel("training demonstrations")
        ax.set_ylabel("RMSE vs true angle (deg)")
        ax.set_title(f"unseen objects, {title} (dotted: paper protocol)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(doc: dict) -> str:
    rec = doc["recommendation"]
    best, pick = rec["best"], rec["recommended"]
    return f"""# Learning curve: the predictive model on unseen objects

Generated by `benchmarks/{doc.get("command", "learning_curve.py")}` ({doc["date"]}, {doc["machine"]},
{doc["wall_s"]:.0f} s on one core of a machine shared with other jobs; datasets collected in the run).
Unseen objects: {doc["eval"]["objects"]} objects of the documented distribution drawn with
evaluation seed {doc["eval"]["seed"]} (never used in training), {doc["eval"]["demos_per_object"]}
demonstrations each ({doc["eval"]["frames"]} frames). Training sets: demonstrations from the
distribution (training object seed {TRAIN_OBJECT_SEED}), of {FEW_OBJECTS} objects or one object
per demonstration, and the paper's protocol (one object family, the `paper` row). RMSE against
the true future angle, with the ONNX runtime. Training: Adam 1e-3, MSE, early stopping on 20% of
the training demonstrations (at most {TRAIN["max_epochs"]} epochs, patience {TRAIN["patience"]}).

{doc["table"]}

![learning curve](learning_curve.png)

Best at 200 ms: **{best["architecture"]}** on `{best["set"]}` ({best["rmse_step20_deg"]:.2f} deg).
Recommended default (within {RECOMMEND_WITHIN:.0%} of the best: the fewest demonstrations, then
the shortest training):
**{pick["architecture"]}** on {pick["demonstrations"]} demonstrations of {pick["objects_label"]}
(`slipkit collect --objects distribution --episodes {pick["demonstrations"]} --n-objects
{pick["objects"]}`, `slipkit train --architecture {pick["architecture"]}`), step-20 RMSE
{pick["rmse_step20_deg"]:.2f} deg.
"""


def main(argv: list[str] | None = None) -> None:
    import tempfile

    import onnxruntime
    import torch

    from slipkit.pivot.data.dataset import DatasetConfig, build_samples

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(HERE.parent / "docs" / "pivot_model"))
    p.add_argument("--cache", default=str(HERE / "results" / "learning_curve_data"))
    p.add_argument("--quick", action="store_true")
    p.add_argument("--architectures", nargs="+", choices=ARCHITECTURES, default=list(ARCHITECTURES))
    p.add_argument(
        "--render", action="store_true", help="rewrite the .md and .png from the .json only"
    )
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    out, cache = Path(args.out), Path(args.cache)
    out.mkdir(parents=True, exist_ok=True)
    if args.render:
        _write(out, json.loads((out / "learning_curve.json").read_text()))
        return
    t0 = time.perf_counter()
    n_eval = 4 if args.quick else EVAL_OBJECTS
    eval_demo = {"episodes": n_eval * EVAL_DEMOS_PER_OBJECT, "objects": "unseen"}
    eval_demo.update(n_objects=n_eval, object_seed=EVAL_SEED)
    eval_eps = _collect(cache, f"unseen-{n_eval}objects", eval_demo)
    print(f"[curve] {len(eval_eps)} demonstrations of unseen objects", flush=True)
    rows, tmp = [], Path(tempfile.mkdtemp())
    for name, demo in _datasets(args.quick):
        train_eps = _collect(cache, name, demo)
        n_obj = demo.get("n_objects", 1)
        for arch in args.architectures:
            row = {
                "set": name,
                "demonstrations": demo["episodes"],
                "objects": n_obj,
                "objects_label": "one family" if name == "paper" else f"{n_obj} objects",
                "architecture": arch,
                **_train_and_score(train_eps, eval_eps, arch, tmp),
            }
            rows.append(row)
            print(
                f"[curve] {name} {arch}: step 1 {row['rmse_step1_deg']:.2f} deg, step 20 "
                f"{row['rmse_step20_deg']:.2f} deg ({row['train_wall_s']:.0f} s, "
                f"{time.perf_counter() - t0:.0f} s total)",
                flush=True,
            )
    reference = _reference(eval_eps)
    doc = {
        "command": " ".join(["learning_curve.py", *(argv if argv is not None else sys.argv[1:])]),
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(f"torch {torch.__version__}", f"onnxruntime {onnxruntime.__version__}"),
        "quick": args.quick,
        "eval": {
            "objects": n_eval,
            "seed": EVAL_SEED,
            "demos_per_object": EVAL_DEMOS_PER_OBJECT,
            "frames": len(build_samples(eval_eps, DatasetConfig())),
        },
        "train": TRAIN,
        "rows": rows,
        "reference_constant_velocity": reference,
        "recommendation": _recommend(rows),
        "wall_s": time.perf_counter() - t0,
    }
    (out / "learning_curve.json").write_text(json.dumps(doc, indent=2) + "\n")
    _write(out, doc)
    print(f"[curve] wrote {out} in {doc['wall_s']:.0f} s")


def _write(out: Path, doc: dict) -> None:
    """The table, the plot and the markdown report of a run's results."""
    doc["table"] = _table(doc["rows"], doc["reference_constant_velocity"])
    _plot(doc["rows"], out / "learning_curve.png")
    (out / "learning_curve.md").write_text(_markdown(doc))
    print(doc["table"])


if __name__ == "__main__":
    main()
