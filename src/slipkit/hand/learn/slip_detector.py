"""Fit the learned slip detectors on recorded grasps (features of every sample, slip labels).

The inputs are those the detector sees at run time
(:class:`~slipkit.hand.control.slip_detection.LearnedFeatures`); the result is a
:class:`~slipkit.hand.control.slip_detection.LogisticModel`, its numpy runtime. Both fits are
class-balanced and full-batch, so they are deterministic for a seed.
"""

from __future__ import annotations

import math

import numpy as np

from slipkit.core.config import ConfigError
from slipkit.hand.control.slip_detection import (
    LearnedFeatures,
    LogisticModel,
    learned_feature_names,
)

__all__ = ["learned_features_of_trace", "train_logistic", "train_mlp"]


def learned_features_of_trace(
    pressures: np.ndarray, tightening: np.ndarray | None, history: int = 4
) -> np.ndarray:
    """The learned detector's inputs for every sample of a recorded trace."""
    feats = LearnedFeatures(history)
    rows = []
    for t in range(len(pressures)):
        tight = False if tightening is None else bool(tightening[t])
        rows.append(feats.update(np.asarray(pressures[t], float), tight))
    return np.asarray(rows)


def _prepare(x, y, who: str):
    """Labels, the features' mean and spread, the standardised features and the class
    weights (each class weighs half)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.ndim != 2 or len(x) != len(y) or len(np.unique(y)) < 2:
        raise ConfigError(f"{who} needs (n, d) features and labels of both classes")
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-6
    pos = y.mean()
    return y, mean, std, (x - mean) / std, np.where(y > 0.5, 0.5 / pos, 0.5 / (1 - pos))


def train_logistic(
    x: np.ndarray,
    y: np.ndarray,
    history: int = 4,
    l2: float = 1e-3,
    epochs: int = 400,
    learning_rate: float = 0.5,
    threshold: float = 0.0,
) -> LogisticModel:
    """Fit a class-balanced logistic regression by full-batch gradient descent."""
    y, mean, std, z, w_sample = _prepare(x, y, "train_logistic")
    w = np.zeros(x.shape[1])
    b = 0.0
    for _ in range(epochs):
        p = 1.0 / (1.0 + np.exp(-np.clip(z @ w + b, -50, 50)))
        g = (p - y) * w_sample / len(y)
        w -= learning_rate * (z.T @ g + l2 * w)
        b -= learning_rate * float(g.sum())
    return LogisticModel(mean, std, w, b, threshold, history, learned_feature_names(history))


def train_mlp(
    x: np.ndarray,
    y: np.ndarray,
    history: int = 4,
    hidden: int = 24,
    epochs: int = 300,
    learning_rate: float = 0.01,
    l2: float = 1e-4,
    seed: int = 0,
    threshold: float = 0.0,
) -> LogisticModel:
    """Fit a class-balanced one-hidden-layer (tanh) classifier with Adam, full batch."""
    y, mean, std, z, w_sample = _prepare(x, y, "train_mlp")
    w_sample = w_sample / len(y)
    rng = np.random.default_rng(seed)
    params = [
        rng.standard_normal((z.shape[1], hidden)) / math.sqrt(z.shape[1]),
        np.zeros(hidden),
        rng.standard_normal(hidden) / math.sqrt(hidden),
        np.zeros(1),
    ]
    m1 = [np.zeros_like(p) for p in params]
    m2 = [np.zeros_like(p) for p in params]
    for ep in range(1, epochs + 1):
        h = np.tanh(z @ params[0] + params[1])
        out = h @ params[2] + params[3][0]
        g = (1.0 / (1.0 + np.exp(-np.clip(out, -50, 50))) - y) * w_sample
        gh = np.outer(g, params[2]) * (1 - h * h)
        grads = [
            z.T @ gh + l2 * params[0],
            gh.sum(axis=0),
            h.T @ g + l2 * params[2],
            np.array([g.sum()]),
        ]
        for i, gr in enumerate(grads):
            m1[i] = 0.9 * m1[i] + 0.1 * gr
            m2[i] = 0.999 * m2[i] + 0.001 * gr * gr
            step = (m1[i] / (1 - 0.9**ep)) / (np.sqrt(m2[i] / (1 - 0.999**ep)) + 1e-8)
            params[i] = params[i] - learning_rate * step
    return LogisticModel(
        mean,
        std,
        params[2],
        float(params[3][0]),
        threshold,
        history,
        learned_feature_names(history),
        params[0],
        params[1],
    )
