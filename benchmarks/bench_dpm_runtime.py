"""Batch-1 latency of the deep predictive model: control-loop runtimes vs torch eager.

Trains a default-structure model (5 x 128, relu) for a few epochs on random data (latency
does not depend on the weights), exports it, and times one prediction per call with
onnxruntime, the numpy runtime and torch eager, all single-threaded, in the same run.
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


def _time(fn, x, n=20000, warmup=2000) -> np.ndarray:
    for _ in range(warmup):
        fn(x)
    out = np.empty(n)
    for i in range(n):
        t = time.perf_counter_ns()
        fn(x)
        out[i] = time.perf_counter_ns() - t
    return out / 1e3


def main() -> None:
    import onnxruntime
    import torch

    from slipkit.pivot.data.dataset import Samples
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig, export_onnx, train_model
    from slipkit.pivot.model.runtime import PredictiveModel

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    n = 2000
    fake = lambda: Samples(  # noqa: E731
        rng.normal(size=(n, 60)).astype(np.float32),
        rng.normal(size=(n, 20)).astype(np.float32),
        np.zeros((n, 20), np.float32),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n, int),
        np.arange(n),
    )
    result = train_model(fake(), fake(), ModelConfig(), TrainConfig(max_epochs=2))
    path = export_onnx(result, Path(tempfile.mkdtemp()) / "model.onnx", {})
    x = rng.normal(size=60).astype(np.float32)
    xb = x.reshape(1, 60)
    ort_model = PredictiveModel(path, backend="onnxruntime")
    np_model = PredictiveModel(path, backend="numpy")
    net = result.net
    norm = result.normalizer

    def torch_eager(v):
        with torch.no_grad():
            z = torch.from_numpy(norm.inputs(v))
            return net(z).numpy() * norm.y_std + norm.y_mean

    timings = {
        "onnxruntime (PredictiveModel)": _time(ort_model.predict, x),
        "numpy (PredictiveModel)": _time(np_model.predict, x),
        "torch eager (same normalisation)": _time(torch_eager, xb),
    }
    rows = {
        k: {"median_us": float(np.median(v)), "p99_us": float(np.percentile(v, 99))}
        for k, v in timings.items()
    }
    base = rows["torch eager (same normalisation)"]["median_us"]
    result_json = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(
            f"torch {torch.__version__}",
            f"onnxruntime {onnxruntime.__version__}",
            f"numpy {np.__version__}",
        ),
        "model": "60 -> 5 x 128 relu -> 20, batch 1, one thread",
        "latency": rows,
        "speedup_vs_torch_eager": {k: base / v["median_us"] for k, v in rows.items()},
    }
    write_result("dpm_runtime", result_json, width=10)
    for k, v in rows.items():
        print(
            f"{k:34s} median {v['median_us']:7.1f} us   p99 {v['p99_us']:7.1f} us   "
            f"x{result_json['speedup_vs_torch_eager'][k]:.1f} vs torch eager"
        )


if __name__ == "__main__":
    main()
