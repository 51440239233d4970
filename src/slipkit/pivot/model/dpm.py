"""The deep predictive model of paper 000, trained with PyTorch.

``f(s, d, a, g) -> v``: a fully connected network (5 hidden layers by default) from the 60
inputs (56 static taxels, 2 dynamic values, end-effector angle, gripper closing) to the
absolute rotations of the next 20 steps. Adam with learning rate 0.001, mean squared
error, early stopping on the validation split. Inputs and outputs are standardised with
statistics of the training split only; the normalisation is part of the exported model.

Architectures (:attr:`ModelConfig.architecture`): ``mlp`` is the paper's network on the
current frame (the paper's row). Two models with temporal context see a window of the last
``context_frames`` frames (N, K, 60), so they can infer the object online from how its
touch changes: ``stack`` feeds the window side by side into the same MLP; ``gru`` runs a
GRU over the window and the MLP on its last state. All are exported to ONNX by
``torch.onnx.export``; the runtime holds the frame history
(:meth:`~slipkit.pivot.model.runtime.PredictiveModel.predict_step`).

This module imports torch; the control loop uses :mod:`slipkit.pivot.model.runtime` instead.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, param, to_dict, validate
from slipkit.core.progress import progress as progress_bar
from slipkit.pivot.data.dataset import INPUT_FEATURES, Normalizer, Samples
from slipkit.pivot.model.runtime import weights_digest

__all__ = [
    "ModelConfig",
    "TrainConfig",
    "TrainResult",
    "train_model",
    "export_onnx",
    "ACTIVATIONS",
    "ARCHITECTURES",
]

ACTIVATIONS = ("relu", "tanh", "elu", "gelu")
ARCHITECTURES = ("mlp", "stack", "gru")
#: frames of history of a temporal model when ``context_frames`` is 0
DEFAULT_CONTEXT_FRAMES = 10
FORMAT_VERSION = 1


@dataclass(frozen=True)
class ModelConfig:
    """Network structure."""

    hidden: tuple[int, ...] = param(
        (128, 128, 128, 128, 128), ge=1, le=4096, doc="Hidden layer widths (the paper: 5 layers)."
    )
    activation: str = param("relu", choices=ACTIVATIONS, doc="Hidden activation.")
    architecture: str = param(
        "mlp",
        choices=ARCHITECTURES,
        doc="mlp: the paper's network on the current frame; stack: the MLP on the last "
        "context_frames frames side by side; gru: a GRU over the last context_frames frames, "
        "then the MLP on its last state.",
    )
    context_frames: int = param(
        0,
        ge=0,
        le=200,
        doc="Frames a model sees, the current one included (100 Hz); 0: 1 for mlp, "
        f"{DEFAULT_CONTEXT_FRAMES} for stack and gru.",
    )
    recurrent_units: int = param(64, ge=4, le=1024, doc="gru: hidden units of the GRU.")

    def __post_init__(self) -> None:
        validate(self)
        if not self.hidden:
            raise ConfigError("hidden must list at least one layer width")
        if self.architecture == "mlp" and self.context_frames > 1:
            raise ConfigError(
                f"context_frames = {self.context_frames}: the mlp sees one frame; allowed 0 or 1 "
                "(choose architecture stack or gru for a temporal model)"
            )
        if self.architecture != "mlp" and self.context_frames == 1:
            raise ConfigError(
                f"context_frames = 1: a temporal model ({self.architecture}) needs a history; "
                "allowed 0 (the default) or [2, 200]"
            )

    @property
    def frames(self) -> int:
        """Frames of the model's input window (1 for the mlp)."""
        if self.architecture == "mlp":
            return 1
        return self.context_frames or DEFAULT_CONTEXT_FRAMES


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation (the paper: Adam, learning rate 0.001, MSE)."""

    learning_rate: float = param(0.001, gt=0.0, le=1.0, doc="Adam learning rate.")
    batch_size: int = param(256, ge=1, le=65536, doc="Mini-batch size.")
    max_epochs: int = param(300, ge=1, le=100000, doc="Upper bound on epochs.")
    patience: int = param(
        20, ge=1, le=10000, doc="Early stopping: epochs without validation improvement."
    )
    seed: int = param(0, ge=0, doc="Initialisation and shuffling seed.")
    threads: int = param(1, ge=1, le=256, doc="torch intra-op threads.")

    def __post_init__(self) -> None:
        validate(self)


@dataclass
class TrainResult:
    net: object  # the torch module (standardised in, standardised out)
    normalizer: Normalizer
    model_cfg: ModelConfig
    train_cfg: TrainConfig
    epochs: int
    best_epoch: int
    best_val_mse_deg2: float
    history: list[dict]
    wall_s: float

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Predictions in degrees, with torch (eager), for comparisons."""
        import torch

        n = self.normalizer
        with torch.no_grad():
            z = torch.from_numpy(n.inputs(x))
            out = self.net(z).numpy()
        return out * n.y_std + n.y_mean


def _act(name: str):
    import torch.nn as nn

    return {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "gelu": nn.GELU}[name]


def _mlp(model_cfg: ModelConfig, n_in: int, n_out: int):
    import torch.nn as nn

    act = _act(model_cfg.activation)
    layers, width = [], n_in
    for h in model_cfg.hidden:
        layers += [nn.Linear(width, h), act()]
        width = h
    layers.append(nn.Linear(width, n_out))
    return nn.Sequential(*layers)


def _build(model_cfg: ModelConfig, n_in: int, n_out: int):
    """The network on standardised inputs: (N, 60) for the mlp, (N, K, 60) windows else."""
    import torch.nn as nn

    if model_cfg.architecture == "mlp":
        return _mlp(model_cfg, n_in, n_out)
    if model_cfg.architecture == "stack":
        return nn.Sequential(nn.Flatten(1), _mlp(model_cfg, n_in * model_cfg.frames, n_out))

    class RecurrentNet(nn.Module):
        """A GRU over the window; the MLP head on its state after the current frame."""

        def __init__(self) -> None:
            super().__init__()
            self.gru = nn.GRU(n_in, model_cfg.recurrent_units, batch_first=True)
            self.head = _mlp(model_cfg, model_cfg.recurrent_units, n_out)

        def forward(self, x):
            states, _ = self.gru(x)
            return self.head(states[:, -1])

    return RecurrentNet()


def train_model(
    train: Samples,
    val: Samples,
    model_cfg: ModelConfig | None = None,
    train_cfg: TrainConfig | None = None,
    progress=None,
) -> TrainResult:
    """Train on ``train`` with early stopping on ``val``; returns the best-validation weights."""
    torch = _torch()

    model_cfg = model_cfg or ModelConfig()
    train_cfg = train_cfg or TrainConfig()
    torch.set_num_threads(train_cfg.threads)
    torch.manual_seed(train_cfg.seed)
    for name, part in (("training", train), ("validation", val)):
        if len(part.x) == 0:
            raise ConfigError(f"the {name} split has no samples: record more demonstrations")
        if not (np.all(np.isfinite(part.x)) and np.all(np.isfinite(part.y))):
            raise ConfigError(
                f"the {name} samples hold values that are not finite (NaN or inf in the "
                "dataset's inputs or labels): the dataset is damaged"
            )
    frames = model_cfg.frames
    for name, part in (("training", train), ("validation", val)):
        got = 1 if part.x.ndim == 2 else part.x.shape[1]
        if got != frames:
            raise ConfigError(
                f"the {name} samples hold windows of {got} frames; the model "
                f"({model_cfg.architecture}) takes {frames} (build_samples(context_frames=...))"
            )
    norm = Normalizer.fit(train)
    xt = torch.from_numpy(norm.inputs(train.x))
    yt = torch.from_numpy((train.y - norm.y_mean) / norm.y_std)
    xv = torch.from_numpy(norm.inputs(val.x))
    yv = val.y
    net = _build(model_cfg, train.x.shape[-1], train.y.shape[1])
    opt = torch.optim.Adam(net.parameters(), lr=train_cfg.learning_rate)
    loss_fn = torch.nn.MSELoss()
    gen = torch.Generator().manual_seed(train_cfg.seed)
    best = (math.inf, 0, None)
    history = []
    t0 = time.perf_counter()
    epoch = 0
    # a bar on a terminal (plain lines in logs); early stopping ends it before max_epochs
    bar = progress_bar(train_cfg.max_epochs, "[train] epochs", unit="epochs") if progress else None
    for epoch in range(1, train_cfg.max_epochs + 1):
        net.train()
        perm = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for i in range(0, len(xt), train_cfg.batch_size):
            idx = perm[i : i + train_cfg.batch_size]
            opt.zero_grad()
            loss = loss_fn(net(xt[idx]), yt[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        net.eval()
        with torch.no_grad():
            pred = net(xv).numpy() * norm.y_std + norm.y_mean
        val_mse = float(np.mean((pred - yv) ** 2))
        history.append({"epoch": epoch, "train_loss": total / len(xt), "val_mse_deg2": val_mse})
        if val_mse < best[0]:
            best = (val_mse, epoch, {k: v.clone() for k, v in net.state_dict().items()})
        if bar is not None:
            bar.update(
                1,
                f"val RMSE {math.sqrt(val_mse):.2f} deg (best {math.sqrt(best[0]):.2f} at {best[1]})",
            )
        if epoch - best[1] >= train_cfg.patience:
            break
    if best[2] is None:
        raise ConfigError("training diverged: the validation error was never finite")
    if bar is not None:
        bar.close()
    net.load_state_dict(best[2])
    net.eval()
    return TrainResult(
        net, norm, model_cfg, train_cfg, epoch, best[1], best[0], history, time.perf_counter() - t0
    )


def _torch():
    """torch, or a clear error: training is the optional ``slipkit[train]`` install."""
    try:
        import torch
    except ImportError:
        raise ConfigError(
            "training the predictive model needs torch: pip install 'slipkit[train]' "
            "(the control loop and the evaluations run without it)"
        ) from None
    return torch


def _exportable(result: TrainResult):
    """The network with its normalisation, as one module: raw inputs -> degrees. Parameter
    names (``x_mean``, ``layer{k}.weight``, ...) become the ONNX initializer names that
    the numpy runtime reads."""
    torch = _torch()
    nn = torch.nn
    norm = result.normalizer
    temporal = result.model_cfg.architecture != "mlp"
    linears = [] if temporal else [m for m in result.net if hasattr(m, "weight")]
    act = _act(result.model_cfg.activation)

    class Exported(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            for name in ("x_mean", "x_scale", "y_mean", "y_std"):
                self.register_buffer(name, torch.from_numpy(np.asarray(getattr(norm, name))))
            if temporal:  # (N, K, 60) windows; the numpy runtime refuses these
                self.net = result.net
            for k, layer in enumerate(linears):
                setattr(self, f"layer{k}", layer)
            self.act = act()
            self.n = len(linears)

        def forward(self, x):
            h = (x - self.x_mean) * self.x_scale
            if temporal:
                return self.net(h) * self.y_std + self.y_mean
            for k in range(self.n):
                h = getattr(self, f"layer{k}")(h)
                if k < self.n - 1:
                    h = self.act(h)
            return h * self.y_std + self.y_mean

    return Exported().eval()


def _onnx_model(result: TrainResult):
    """The network as an ONNX model through ``torch.onnx.export`` (opset 18, batch axis
    dynamic), with its producer, version and description filled."""
    import logging
    import warnings

    import onnx

    import slipkit

    torch = _torch()
    n_in = len(result.normalizer.x_mean)
    cfg = result.model_cfg
    shape = (2, n_in) if cfg.architecture == "mlp" else (2, cfg.frames, n_in)
    # the exporter's own notices (deprecations; torchvision's ops it skips) are not ours
    registration = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = registration.level
    registration.setLevel(logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        # the GRU's flattened weights, which the exporter reads as constants
        warnings.filterwarnings("ignore", message=".*_flat_weights", category=UserWarning)
        program = torch.onnx.export(
            _exportable(result), (torch.zeros(*shape),), input_names=["x"],
            output_names=["v"], dynamic_shapes=({0: torch.export.Dim("batch")},),
            opset_version=18, dynamo=True, verbose=False,
        )  # fmt: skip
    registration.setLevel(level)
    model = program.model_proto
    model.graph.name = "slipkit_dpm"
    model.producer_name = "slipkit"
    model.producer_version = f"{slipkit.__version__} (torch {torch.__version__})"
    model.model_version = FORMAT_VERSION
    mlp = f"MLP {'x'.join(str(h) for h in cfg.hidden)} {cfg.activation}"
    structure = {
        "mlp": f"{mlp} on the current frame",
        "stack": f"{mlp} on the last {cfg.frames} frames side by side",
        "gru": f"GRU {cfg.recurrent_units} over the last {cfg.frames} frames, then {mlp}",
    }[cfg.architecture]
    window = "" if cfg.architecture == "mlp" else f" x {cfg.frames} frames (oldest first)"
    model.doc_string = (
        f"slipkit deep predictive model (paper 000): the paper's inputs x (batch{window} x "
        f"{n_in}: static taxels kPa, dynamic, end-effector angle deg, gripper closing) -> "
        f"the next {len(result.normalizer.y_mean)} absolute rotations v (deg, 100 Hz). "
        f"{structure}; normalisation inside; "
        "schema and training metadata in metadata_props['slipkit']."
    )
    onnx.checker.check_model(model)
    return model


def export_onnx(result: TrainResult, path: str | Path, metadata: dict) -> Path:
    """Write one self-contained ONNX file: normalisation + network, metadata in the file.

    The graph maps the raw 60 inputs (float32, batch x 60; a temporal model: batch x
    context_frames x 60, oldest frame first) to the 20 predicted absolute rotations in degrees; it is exported with ``torch.onnx.export`` (:func:`_onnx_model`:
    producer, ``model_version`` and ``doc_string`` filled); ``metadata_props["slipkit"]``
    holds the input schema (feature order, units), the horizon, the normalisation statistics
    and the training metadata.
    """
    import onnx

    norm = result.normalizer
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = _onnx_model(result)
    meta = {
        "format_version": FORMAT_VERSION,
        "inputs": [{"feature": f, "size": n, "unit": u} for f, n, u in INPUT_FEATURES],
        "n_inputs": int(len(norm.x_mean)),
        "horizon": int(len(norm.y_mean)),
        "context_frames": result.model_cfg.frames,
        "output_unit": "deg",
        "model": to_dict(result.model_cfg),
        "normalization": {
            k: getattr(norm, k).tolist() for k in ("x_mean", "x_scale", "y_mean", "y_std")
        },
        "training": {
            **to_dict(result.train_cfg),
            "epochs": result.epochs,
            "best_epoch": result.best_epoch,
            "best_val_rmse_deg": math.sqrt(result.best_val_mse_deg2),
            "wall_s": result.wall_s,
            **metadata,
        },
    }
    meta["weights_sha256"] = weights_digest(model)  # checked on load (runtime)
    entry = model.metadata_props.add()
    entry.key, entry.value = "slipkit", json.dumps(meta)
    tmp = path.with_name(path.name + ".tmp")
    onnx.save(model, str(tmp))
    tmp.replace(path)
    return path
