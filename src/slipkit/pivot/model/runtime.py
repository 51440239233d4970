"""The deep predictive model in the control loop: no torch.

Loads the single ONNX file written by :func:`slipkit.pivot.model.dpm.export_onnx` and runs it
with onnxruntime (default) or numpy (float32 matrix products on the same weights). Loading
parses protobuf only, never pickle, and checks the file's input schema against the
features the caller will feed, refusing a mismatch with a clear error.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError

__all__ = ["PredictiveModel", "PAPER_INPUTS"]

#: The input schema of the pivot world's observation (``PivotObservation.paper_inputs``).
PAPER_INPUTS: tuple[tuple[str, int, str], ...] = (
    ("observation.tactile.static", 56, "kPa"),
    ("observation.tactile.dynamic", 2, "a.u."),
    ("observation.ee_angle", 1, "deg"),
    ("observation.gripper_closing", 1, "counts 0..255"),
)

_ACT = {
    "relu": lambda z: np.maximum(z, 0.0, out=z),
    "tanh": np.tanh,
    "elu": lambda z: np.where(z > 0, z, np.expm1(np.minimum(z, 0.0))).astype(np.float32),
    "gelu": lambda z: (0.5 * z * (1.0 + _erf(z / np.float32(np.sqrt(2.0))))).astype(np.float32),
}


def _erf(z: np.ndarray) -> np.ndarray:
    from scipy.special import erf

    return erf(z).astype(np.float32)


class PredictiveModel:
    """Batch or single-sample predictions of the next ``horizon`` absolute rotations (deg).

    Args:
        path: the ``.onnx`` artifact.
        expected_inputs: (feature, size, unit) triples the caller will provide, in order;
            default: the pivot world's paper inputs.
        backend: "onnxruntime" or "numpy".
    """

    def __init__(
        self,
        path: str | Path,
        expected_inputs: tuple[tuple[str, int, str], ...] = PAPER_INPUTS,
        backend: str = "onnxruntime",
    ) -> None:
        import onnx

        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"model file {str(path)!r} does not exist")
        try:
            proto = onnx.load(str(path))
        except Exception as err:
            raise ConfigError(f"{path.name}: not a readable ONNX model ({err})") from None
        props = {p.key: p.value for p in proto.metadata_props}
        if "slipkit" not in props:
            raise ConfigError(f"{path.name}: no slipkit metadata; not a slipkit predictive model")
        self.metadata = json.loads(props["slipkit"])
        schema = [(i["feature"], i["size"], i["unit"]) for i in self.metadata["inputs"]]
        expected = [tuple(e) for e in expected_inputs]
        if schema != expected:
            raise ConfigError(
                f"{path.name}: input schema mismatch. The model expects "
                + ", ".join(f"{f}[{n}] ({u})" for f, n, u in schema)
                + "; the observations provide "
                + ", ".join(f"{f}[{n}] ({u})" for f, n, u in expected)
            )
        self.horizon = int(self.metadata["horizon"])
        self.n_inputs = int(self.metadata["n_inputs"])
        self.backend = backend
        if backend == "onnxruntime":
            import onnxruntime as ort

            opts = ort.SessionOptions()
            opts.intra_op_num_threads = 1
            opts.inter_op_num_threads = 1
            opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
            opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            self._session = ort.InferenceSession(
                proto.SerializeToString(), opts, providers=["CPUExecutionProvider"]
            )
            self._run = self._session.run
        elif backend == "numpy":
            self._load_numpy(proto)
        else:
            raise ConfigError(
                f"backend = {backend!r} is not allowed: one of 'onnxruntime', 'numpy'"
            )

    def _load_numpy(self, proto) -> None:
        from onnx import numpy_helper

        init = {t.name: numpy_helper.to_array(t) for t in proto.graph.initializer}
        self._x_mean = init["x_mean"]
        self._x_scale = init["x_scale"]
        self._y_mean = init["y_mean"]
        self._y_std = init["y_std"]
        n_layers = len(self.metadata["model"]["hidden"]) + 1
        self._layers = [
            (np.ascontiguousarray(init[f"layer{k}.weight"].T), init[f"layer{k}.bias"])
            for k in range(n_layers)
        ]
        act = self.metadata["model"]["activation"]
        if act not in _ACT:
            raise ConfigError(f"activation {act!r} has no numpy kernel; use backend='onnxruntime'")
        self._act = _ACT[act]

    def predict(self, x: np.ndarray) -> np.ndarray:
        """(60,) -> (horizon,), or (N, 60) -> (N, horizon)."""
        x = np.asarray(x, dtype=np.float32)
        single = x.ndim == 1
        batch = x.reshape(1, -1) if single else x
        if batch.shape[1] != self.n_inputs:
            raise ConfigError(f"input has {batch.shape[1]} values, the model takes {self.n_inputs}")
        if self.backend == "onnxruntime":
            out = self._run(None, {"x": batch})[0]
        else:
            z = (batch - self._x_mean) * self._x_scale
            for w, b in self._layers[:-1]:
                z = self._act(z @ w + b)
            w, b = self._layers[-1]
            out = (z @ w + b) * self._y_std + self._y_mean
        return out[0] if single else out
