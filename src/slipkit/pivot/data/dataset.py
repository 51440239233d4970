"""Training samples from demonstrations: inputs, 20-step targets, splits, normalisation.

Targets are built at load time. For frame ``t`` of an episode with labels ``y``, the
paper's output vector is ``v_t = (y[t+1], ..., y[t+H])`` (the absolute rotations of the
next ``H`` = 20 steps). **Episode-end rule:** where ``t+k`` runs past the last recorded
frame, the last label is repeated (the recording ends just past 180 degrees, where the
bar comes to hang). Samples whose own label is below 0 or above 180 degrees are then
removed, as in the paper.

Splits (70/20/10 by default): ``episodes`` holds out whole demonstrations (default; no
leak), ``samples`` splits frames at random as the paper did, which puts near-duplicate
neighbouring frames of one demonstration on both sides of the split.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError, param, validate
from slipkit.pivot.data.lerobot import DatasetEpisode

__all__ = [
    "DatasetConfig",
    "Samples",
    "INPUT_FEATURES",
    "build_samples",
    "context_windows",
    "split_samples",
    "Normalizer",
]

#: The model's input, in order, and the dataset features they come from.
INPUT_FEATURES: tuple[tuple[str, int, str], ...] = (
    ("observation.tactile.static", 56, "kPa"),
    ("observation.tactile.dynamic", 2, "a.u."),
    ("observation.ee_angle", 1, "deg"),
    ("observation.gripper_closing", 1, "counts 0..255"),
)


@dataclass(frozen=True)
class DatasetConfig:
    """How samples, targets and splits are made from a dataset."""

    horizon: int = param(20, ge=1, le=200, doc="Future steps predicted (the paper: 20 at 100 Hz).")
    label: str = param(
        "accel_angle",
        choices=("accel_angle", "true_angle"),
        doc="Label source (the paper: accelerometer).",
    )
    split: str = param(
        "episodes", choices=("episodes", "samples"), doc="Hold out whole episodes, or frames."
    )
    train_fraction: float = param(0.7, gt=0.0, lt=1.0, doc="Share of the training split.")
    val_fraction: float = param(
        0.2, gt=0.0, lt=1.0, doc="Share of the validation split (rest: test)."
    )
    min_label_deg: float = param(
        0.0, unit="deg", ge=-90.0, le=90.0, doc="Samples below are removed."
    )
    max_label_deg: float = param(
        180.0, unit="deg", ge=90.0, le=360.0, doc="Samples above are removed."
    )
    label_median_frames: int = param(
        0,
        ge=0,
        le=51,
        doc="Offline label clean-up: centred running median over this many frames (odd; 0 = "
        "raw labels, as the paper). Removes the accelerometer's contact-bounce spikes without lag.",
    )
    seed: int = param(0, ge=0, doc="Split seed.")

    def __post_init__(self) -> None:
        validate(self)
        if self.train_fraction + self.val_fraction >= 1.0:
            raise ConfigError(
                "train_fraction + val_fraction must be < 1 (the rest is the test split)"
            )


@dataclass
class Samples:
    """Aligned sample arrays (N rows)."""

    x: np.ndarray  # (N, 60) inputs, or (N, K, 60) windows of the last K frames
    y: np.ndarray  # (N, H) future labels
    y_true: np.ndarray  # (N, H) future true angles (for evaluation)
    label: np.ndarray  # (N,) current label
    true_angle: np.ndarray  # (N,) current true angle
    episode: np.ndarray  # (N,) episode index
    frame: np.ndarray  # (N,) frame index within the episode

    def take(self, idx: np.ndarray) -> Samples:
        return Samples(**{k: v[idx] for k, v in self.__dict__.items()})

    def __len__(self) -> int:
        return len(self.x)


def _future(values: np.ndarray, horizon: int) -> np.ndarray:
    n = len(values)
    idx = np.minimum(np.arange(n)[:, None] + np.arange(1, horizon + 1)[None, :], n - 1)
    return values[idx]


def episode_inputs(ep: DatasetEpisode) -> np.ndarray:
    """The (T, 60) input matrix of one episode, in :data:`INPUT_FEATURES` order."""
    return np.concatenate(
        [ep.arrays[name].reshape(len(ep), -1) for name, _, _ in INPUT_FEATURES], axis=1
    ).astype(np.float32)


def median_filter(values: np.ndarray, frames: int) -> np.ndarray:
    """Centred running median (edges padded with the end values); ``frames`` <= 1: unchanged."""
    values = np.asarray(values, np.float32)
    if frames <= 1:
        return values
    half = frames // 2
    padded = np.concatenate([np.full(half, values[0]), values, np.full(half, values[-1])])
    return np.median(np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1), axis=1).astype(
        np.float32
    )


def context_windows(inputs: np.ndarray, frames: int) -> np.ndarray:
    """(T, F) inputs -> (T, frames, F): row ``t`` holds frames ``t - frames + 1 .. t`` (oldest
    first); before the episode's first frame, the first frame repeats (as the runtime's
    history starts: :meth:`~slipkit.pivot.model.runtime.PredictiveModel.predict_step`)."""
    idx = np.maximum(np.arange(len(inputs))[:, None] + np.arange(1 - frames, 1)[None, :], 0)
    return inputs[idx]


def build_samples(
    episodes: list[DatasetEpisode], cfg: DatasetConfig, context_frames: int = 1
) -> Samples:
    """Samples of ``episodes``; with ``context_frames`` > 1, ``x`` holds each sample's
    window of the last ``context_frames`` frames, (N, context_frames, 60)
    (:func:`context_windows`), for the temporal models."""
    parts = []
    for ep in episodes:
        lab = median_filter(ep.arrays[f"label.{cfg.label}"].reshape(-1), cfg.label_median_frames)
        true = ep.arrays["label.true_angle"].reshape(-1).astype(np.float32)
        keep = (lab >= cfg.min_label_deg) & (lab <= cfg.max_label_deg)
        n = len(ep)
        x = episode_inputs(ep)
        if context_frames > 1:
            x = context_windows(x, context_frames)
        parts.append(
            (
                x[keep],
                _future(lab, cfg.horizon)[keep],
                _future(true, cfg.horizon)[keep],
                lab[keep],
                true[keep],
                np.full(n, ep.index)[keep],
                np.arange(n)[keep],
            )
        )
    cols = [np.concatenate(c) for c in zip(*parts, strict=True)]
    return Samples(*cols)


def split_samples(s: Samples, cfg: DatasetConfig) -> dict[str, Samples]:
    rng = np.random.default_rng(cfg.seed)
    if cfg.split == "episodes":
        eps = np.unique(s.episode)
        rng.shuffle(eps)
        n_tr = max(1, int(round(cfg.train_fraction * len(eps))))
        n_va = max(1, int(round(cfg.val_fraction * len(eps))))
        if n_tr + n_va >= len(eps):
            raise ConfigError(
                f"{len(eps)} episodes are too few for a train/validation/test split by episodes"
            )
        groups = {"train": eps[:n_tr], "val": eps[n_tr : n_tr + n_va], "test": eps[n_tr + n_va :]}
        return {k: s.take(np.isin(s.episode, v)) for k, v in groups.items()}
    idx = rng.permutation(len(s))
    n_tr = int(round(cfg.train_fraction * len(s)))
    n_va = int(round(cfg.val_fraction * len(s)))
    return {
        "train": s.take(np.sort(idx[:n_tr])),
        "val": s.take(np.sort(idx[n_tr : n_tr + n_va])),
        "test": s.take(np.sort(idx[n_tr + n_va :])),
    }


@dataclass
class Normalizer:
    """Per-feature standardisation, fitted on the training split only.

    ``x_scale`` is ``1 / std``; a feature that is constant in the training split (for
    example the end-effector angle, which the paper's protocol holds at 10 degrees) gets
    scale 0, so the model ignores it instead of amplifying any departure from the
    training value into a huge input.
    """

    x_mean: np.ndarray
    x_scale: np.ndarray
    y_mean: np.ndarray
    y_std: np.ndarray

    @classmethod
    def fit(cls, train: Samples) -> Normalizer:
        """Statistics of the training split's current frames (a window's last frame)."""
        x = train.x[:, -1, :] if train.x.ndim == 3 else train.x
        x_std = x.std(0).astype(np.float64)
        y_std = train.y.std(0)
        return cls(
            x.mean(0).astype(np.float32),
            np.where(x_std > 1e-6, 1.0 / np.maximum(x_std, 1e-6), 0.0).astype(np.float32),
            train.y.mean(0).astype(np.float32),
            np.where(y_std > 1e-6, y_std, 1.0).astype(np.float32),
        )

    def inputs(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.x_mean) * self.x_scale).astype(np.float32)
