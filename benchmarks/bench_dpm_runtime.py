"""Per-step latency of the deep predictive models: control-loop runtimes vs torch eager.

For each architecture (the paper's MLP, 5 x 128 relu; the frame-stack MLP and the GRU with
temporal context, :class:`slipkit.pivot.model.dpm.ModelConfig` defaults otherwise), trains
for two epochs on random data (latency does not depend on the weights), exports it, and
times one control step per call, all single-threaded, in the same run:

* ``onnxruntime predict_step``: :meth:`PredictiveModel.predict_step` with one frame (the
  temporal models shift their held history and run the window);
* ``numpy predict``: the MLP only (the numpy backend refuses temporal models);
* ``torch eager``: the trained module on the same normalised input (the window for the
  temporal models).

Prints median and p99 per call; writes benchmarks/results/dpm_runtime.json.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from _common import machine, write_result  # noqa: E402

ARCHITECTURES = ("mlp", "stack", "gru")


def _time(fn, x, n=20000, warmup=2000) -> np.ndarray:
    for _ in range(warmup):
        fn(x)
    out = np.empty(n)
    for i in range(n):
        t = time.perf_counter_ns()
        fn(x)
        out[i] = time.perf_counter_ns() - t
    return out / 1e3


def _fake_samples(rng, n: int, frames: int):
    from slipkit.pivot.data.dataset import Samples

    shape = (n, 60) if frames == 1 else (n, frames, 60)
    return Samples(
        rng.normal(size=shape).astype(np.float32),
        rng.normal(size=(n, 20)).astype(np.float32),
        np.zeros((n, 20), np.float32),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n, int),
        np.arange(n),
    )


def _bench_architecture(arch: str, rng, n_calls: int) -> tuple[str, dict]:
    import torch

    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, export_onnx, train_model
    from slipkit.pivot.model.runtime import PredictiveModel

    cfg = ModelConfig(architecture=arch)
    k = cfg.frames
    result = train_model(
        _fake_samples(rng, 2000, k), _fake_samples(rng, 500, k), cfg, TrainConfig(max_epochs=2)
    )
    path = export_onnx(result, Path(tempfile.mkdtemp()) / "model.onnx", {})
    x = rng.normal(size=60).astype(np.float32)
    window = np.tile(x, (1, k, 1)) if k > 1 else x.reshape(1, 60)
    ort_model = PredictiveModel(path, backend="onnxruntime")
    ort_model.reset()
    net, norm = result.net, result.normalizer

    def torch_eager(v):
        with torch.no_grad():
            return net(torch.from_numpy(norm.inputs(v))).numpy() * norm.y_std + norm.y_mean

    timings = {"onnxruntime predict_step": _time(ort_model.predict_step, x, n_calls)}
    if arch == "mlp":
        timings["numpy predict"] = _time(PredictiveModel(path, backend="numpy").predict, x, n_calls)
    timings["torch eager"] = _time(torch_eager, window, n_calls // 4, n_calls // 40)
    rows = {
        name: {"median_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99))}
        for name, v in timings.items()
    }
    base = rows["torch eager"]["median_us"]
    for row in rows.values():
        row["speedup_vs_torch_eager"] = base / row["median_us"]
    hidden = "x".join(str(h) for h in cfg.hidden)
    what = {
        "mlp": f"60 -> {hidden} {cfg.activation} -> 20",
        "stack": f"{k} frames x 60 -> {hidden} {cfg.activation} -> 20",
        "gru": f"{k} frames x 60 -> GRU {cfg.recurrent_units} -> {hidden} {cfg.activation} -> 20",
    }[arch]
    return arch, {"model": what, "context_frames": k, "latency": rows}


def main(n_calls: int = 20000) -> None:
    import onnxruntime
    import torch

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    models = dict(_bench_architecture(a, rng, n_calls) for a in ARCHITECTURES)
    result_json = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(
            f"torch {torch.__version__}",
            f"onnxruntime {onnxruntime.__version__}",
            f"numpy {np.__version__}",
        ),
        "setting": "batch 1, one thread, one control step per call",
        "models": models,
    }
    write_result("dpm_runtime", result_json, width=10)
    for arch, entry in models.items():
        print(f"{arch}: {entry['model']}")
        for name, v in entry["latency"].items():
            print(
                f"  {name:26s} median {v['median_us']:7.1f} us   p99 {v['p99_us']:7.1f} us   "
                f"x{v['speedup_vs_torch_eager']:.1f} vs torch eager"
            )


if __name__ == "__main__":
    main()
