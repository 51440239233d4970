"""The deep predictive model in the control loop: no torch.

Loads the single ONNX file written by :func:`slipkit.pivot.model.dpm.export_onnx` and runs it
with onnxruntime (default) or numpy (float32 matrix products on the same weights). Loading
parses protobuf only, never pickle, and refuses with a clear error (file and field) a file
that is too large or not ONNX, metadata that is missing or malformed, an input schema that
differs from the features the caller will feed, weights whose SHA-256 differs from the one
recorded at export (:func:`weights_digest`) or that are not finite, a graph whose input or
output size differs from the metadata's ``n_inputs`` and ``horizon``, and a model whose
prediction on a neutral input is not ``horizon`` finite values.

Temporal models (architectures ``stack`` and ``gru``, :mod:`slipkit.pivot.model.dpm`) take
a window of the last ``context_frames`` frames. The runtime holds that history: call
:meth:`PredictiveModel.reset` at the start of an episode and
:meth:`PredictiveModel.predict_step` with every frame (100 Hz) from then on; before the
window is full the first frame repeats, as in training. For the paper's MLP ``reset`` does
nothing and ``predict_step(x)`` is ``predict(x)``, so a controller calls both uniformly.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError

__all__ = ["PredictiveModel", "PAPER_INPUTS", "weights_digest", "MAX_MODEL_BYTES"]

#: Model files larger than this are refused (the paper's 5 x 128 network is ~0.3 MB).
MAX_MODEL_BYTES = 64 * 1024 * 1024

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
        if backend not in ("onnxruntime", "numpy"):
            raise ConfigError(
                f"backend = {backend!r} is not allowed: one of 'onnxruntime', 'numpy'"
            )
        path = Path(path)
        proto = _read_proto(path)
        self.metadata = _metadata(proto, path.name)
        schema = [(i["feature"], int(i["size"]), i["unit"]) for i in self.metadata["inputs"]]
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
        self.architecture = str(self.metadata["model"].get("architecture", "mlp"))
        #: frames of history the model sees (1: the paper's single-frame MLP)
        self.context_frames = int(self.metadata.get("context_frames", 1))
        self._history: np.ndarray | None = None
        _check_graph(proto, path.name, self.metadata)
        if backend == "numpy" and self.context_frames > 1:
            raise ConfigError(
                f"{path.name}: backend = 'numpy' runs the paper's MLP only; this is a temporal "
                f"model ({self.architecture}, {self.context_frames} frames): use "
                "backend='onnxruntime'"
            )
        self.backend = backend
        if backend == "onnxruntime":
            import onnxruntime as ort

            opts = ort.SessionOptions()
            opts.intra_op_num_threads = 1
            opts.inter_op_num_threads = 1
            opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
            opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            try:
                self._session = ort.InferenceSession(
                    proto.SerializeToString(), opts, providers=["CPUExecutionProvider"]
                )
            except Exception as err:
                raise ConfigError(
                    f"{path.name}: onnxruntime cannot run the graph ({_short(err)})"
                ) from None
            self._run = self._session.run
        else:
            self._load_numpy(proto, path.name)
        self._probe(path.name)

    def _probe(self, name: str) -> None:
        """A prediction on the normalisation's mean input: ``horizon`` finite values."""
        x = np.asarray(self.metadata["normalization"]["x_mean"], dtype=np.float32)
        if self.context_frames > 1:
            x = np.tile(x, (self.context_frames, 1))
        try:
            y = np.asarray(self.predict(x))
        except Exception as err:
            raise ConfigError(f"{name}: the model does not run ({_short(err)})") from None
        if y.shape != (self.horizon,) or not np.all(np.isfinite(y)):
            raise ConfigError(
                f"{name}: a prediction gives shape {y.shape}, finite: {bool(np.all(np.isfinite(y)))}; "
                f"expected {self.horizon} finite values (metadata horizon)"
            )

    def _load_numpy(self, proto, name: str) -> None:
        from onnx import numpy_helper

        init = {t.name: numpy_helper.to_array(t) for t in proto.graph.initializer}
        n_layers = len(self.metadata["model"]["hidden"]) + 1
        needed = ["x_mean", "x_scale", "y_mean", "y_std"] + [
            f"layer{k}.{p}" for k in range(n_layers) for p in ("weight", "bias")
        ]
        missing = [n for n in needed if n not in init]
        if missing:
            raise ConfigError(f"{name}: the graph has no initializer {missing[0]!r}")
        self._x_mean = init["x_mean"]
        self._x_scale = init["x_scale"]
        self._y_mean = init["y_mean"]
        self._y_std = init["y_std"]
        self._layers = [
            (np.ascontiguousarray(init[f"layer{k}.weight"].T), init[f"layer{k}.bias"])
            for k in range(n_layers)
        ]
        act = self.metadata["model"]["activation"]
        if act not in _ACT:
            raise ConfigError(f"activation {act!r} has no numpy kernel; use backend='onnxruntime'")
        self._act = _ACT[act]

    def reset(self) -> None:
        """Forget the frame history (a new episode); nothing to forget for the MLP."""
        self._history = None

    def predict_step(self, x: np.ndarray) -> np.ndarray:
        """One frame's 60 inputs -> (horizon,): the prediction from this frame and the
        history held since :meth:`reset` (the MLP: this frame alone)."""
        x = np.asarray(x, dtype=np.float32)
        if x.shape != (self.n_inputs,):
            raise ConfigError(
                f"predict_step takes one frame of {self.n_inputs} values, got shape {x.shape}"
            )
        if self.context_frames == 1:
            return self.predict(x)
        if self._history is None:
            self._history = np.tile(x, (1, self.context_frames, 1))
        else:
            self._history[0, :-1] = self._history[0, 1:]
            self._history[0, -1] = x
        return self._session_run(self._history)[0]

    def _session_run(self, batch: np.ndarray) -> np.ndarray:
        return self._run(None, {"x": batch})[0]

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The MLP: (60,) -> (horizon,), or (N, 60) -> (N, horizon). A temporal model:
        windows (K, 60) -> (horizon,), or (N, K, 60) -> (N, horizon), oldest frame first."""
        x = np.asarray(x, dtype=np.float32)
        if self.context_frames > 1:
            return self._predict_windows(x)
        single = x.ndim == 1
        batch = x.reshape(1, -1) if single else x
        if batch.ndim != 2 or batch.shape[1] != self.n_inputs:
            raise ConfigError(
                f"input has {batch.shape[-1]} values, the model takes {self.n_inputs}"
            )
        if self.backend == "onnxruntime":
            out = self._run(None, {"x": batch})[0]
        else:
            z = (batch - self._x_mean) * self._x_scale
            for w, b in self._layers[:-1]:
                z = self._act(z @ w + b)
            w, b = self._layers[-1]
            out = (z @ w + b) * self._y_std + self._y_mean
        return out[0] if single else out

    def _predict_windows(self, x: np.ndarray) -> np.ndarray:
        single = x.ndim == 2
        batch = x[None] if single else x
        k, n = self.context_frames, self.n_inputs
        if batch.ndim != 3 or batch.shape[1:] != (k, n):
            raise ConfigError(
                f"input has shape {x.shape}; this temporal model ({self.architecture}) takes "
                f"windows ({k}, {n}) or (N, {k}, {n}), oldest frame first, or one frame of "
                f"{n} values at a time through predict_step"
            )
        out = self._session_run(np.ascontiguousarray(batch))
        return out[0] if single else out


# ----------------------------------------------------------------------------- checks
def _short(err: object, n: int = 200) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= n else text[:n] + "..."


def weights_digest(proto) -> str:
    """SHA-256 of the graph's initializers (name, dtype, shape, raw values; sorted by name):
    recorded in the metadata at export, compared on load."""
    from onnx import numpy_helper

    h = hashlib.sha256()
    for t in sorted(proto.graph.initializer, key=lambda t: t.name):
        a = np.ascontiguousarray(numpy_helper.to_array(t))
        h.update(f"{t.name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _read_proto(path: Path):
    import onnx

    if not path.is_file():
        raise ConfigError(f"model file {str(path)!r} does not exist")
    size = path.stat().st_size
    if size > MAX_MODEL_BYTES:
        raise ConfigError(
            f"{path.name}: {size / 2**20:.0f} MB is too large for a predictive model "
            f"(at most {MAX_MODEL_BYTES / 2**20:.0f} MB)"
        )
    try:
        return onnx.load_from_string(path.read_bytes())
    except Exception as err:
        raise ConfigError(f"{path.name}: not a readable ONNX model ({_short(err)})") from None


def _metadata(proto, name: str) -> dict:
    """The slipkit metadata, its fields checked."""
    props = {p.key: p.value for p in proto.metadata_props}
    if "slipkit" not in props:
        raise ConfigError(f"{name}: no slipkit metadata; not a slipkit predictive model")
    try:
        meta = json.loads(props["slipkit"])
    except ValueError as err:
        raise ConfigError(f"{name}: the slipkit metadata is not JSON ({_short(err)})") from None
    if not isinstance(meta, dict):
        raise ConfigError(f"{name}: the slipkit metadata must be a mapping")
    for key, kind in (("inputs", list), ("n_inputs", int), ("horizon", int), ("model", dict)):
        if not isinstance(meta.get(key), kind) or isinstance(meta.get(key), bool):
            raise ConfigError(f"{name}: metadata field {key!r} must be a {kind.__name__}")
    try:
        schema = [(str(i["feature"]), int(i["size"]), str(i["unit"])) for i in meta["inputs"]]
    except (KeyError, TypeError, ValueError):
        raise ConfigError(
            f"{name}: metadata inputs must be {{feature, size, unit}} entries"
        ) from None
    if not 1 <= meta["horizon"] <= 1000 or not 1 <= meta["n_inputs"] <= 100000:
        raise ConfigError(
            f"{name}: metadata horizon / n_inputs out of range ([1, 1000] / [1, 100000])"
        )
    if sum(n for _, n, _ in schema) != meta["n_inputs"]:
        raise ConfigError(f"{name}: metadata n_inputs differs from the sum of the input sizes")
    frames = meta.get("context_frames", 1)
    if isinstance(frames, bool) or not isinstance(frames, int) or not 1 <= frames <= 200:
        raise ConfigError(f"{name}: metadata context_frames must be an integer in [1, 200]")
    if meta["model"].get("architecture", "mlp") not in ("mlp", "stack", "gru"):
        raise ConfigError(f"{name}: metadata model.architecture must be mlp, stack or gru")
    hidden = meta["model"].get("hidden")
    if not isinstance(hidden, list) or not isinstance(meta["model"].get("activation"), str):
        raise ConfigError(f"{name}: metadata model must give hidden (a list) and activation")
    norm = meta.get("normalization")
    if not isinstance(norm, dict) or len(norm.get("x_mean") or []) != meta["n_inputs"]:
        raise ConfigError(f"{name}: metadata normalization.x_mean must have n_inputs values")
    if not isinstance(meta.get("weights_sha256"), str):
        raise ConfigError(
            f"{name}: no weights checksum in the metadata (exported by an older slipkit?): "
            "train the model again"
        )
    return meta


def _dims(value_info) -> list:
    return [
        d.dim_value if d.HasField("dim_value") else None
        for d in value_info.type.tensor_type.shape.dim
    ]


def _check_graph(proto, name: str, meta: dict) -> None:
    """Weights unchanged since export and finite; input and output sizes as the metadata."""
    from onnx import numpy_helper

    if weights_digest(proto) != meta["weights_sha256"]:
        raise ConfigError(
            f"{name}: the weights' SHA-256 differs from the one recorded at export: the file "
            "was changed or damaged"
        )
    for t in proto.graph.initializer:
        if not np.all(np.isfinite(numpy_helper.to_array(t).astype(np.float64, copy=False))):
            raise ConfigError(f"{name}: weight {t.name!r} holds values that are not finite")
    graph = proto.graph
    if len(graph.input) != 1 or len(graph.output) != 1:
        raise ConfigError(f"{name}: the graph must have one input and one output")
    din, dout = _dims(graph.input[0]), _dims(graph.output[0])
    frames = meta.get("context_frames", 1)
    expected = [meta["n_inputs"]] if frames == 1 else [frames, meta["n_inputs"]]
    if din[1:] != expected:
        raise ConfigError(
            f"{name}: the graph's input has shape {din}, the metadata says "
            f"(batch, {', '.join(str(e) for e in expected)})"
        )
    if len(dout) != 2 or dout[1] not in (None, meta["horizon"]):
        raise ConfigError(
            f"{name}: the graph's output has shape {dout}, the metadata's horizon is {meta['horizon']}"
        )
