"""Fit the learned slip detectors on recorded grasps (features of every sample, slip labels).

The inputs are those the detector sees at run time
(:class:`~slipkit.hand.control.slip_detection.LearnedFeatures`); the result is a
:class:`~slipkit.hand.control.slip_detection.LogisticModel`, its numpy runtime. Both fits use
scikit-learn (``LogisticRegression``, ``MLPClassifier``), class-balanced and full-batch, so
they are deterministic for a seed.
"""

from __future__ import annotations

import warnings

import numpy as np

from slipkit.core.config import ConfigError
from slipkit.hand.control.slip_detection import (
    LearnedFeatures,
    LogisticModel,
    learned_feature_names,
)

__all__ = ["learned_features_of_trace", "train_logistic", "train_mlp"]


def learned_features_of_trace(
    pressures: np.ndarray,
    tightening: np.ndarray | None,
    history: int = 4,
    feature_set: str = "pressure",
    motor_loads: np.ndarray | None = None,
    motor_positions: np.ndarray | None = None,
    moving: np.ndarray | None = None,
    arm_positions: np.ndarray | None = None,
) -> np.ndarray:
    """The learned detector's inputs for every sample of a recorded trace (the motor set
    also reads the trace's motor loads, motor positions, arm-moving flags and arm positions)."""
    feats = LearnedFeatures(history, feature_set=feature_set)
    rows = []
    for t in range(len(pressures)):
        tight = False if tightening is None else bool(tightening[t])
        rows.append(
            feats.update(
                np.asarray(pressures[t], float),
                tight,
                None if motor_loads is None else motor_loads[t],
                None if motor_positions is None else motor_positions[t],
                False if moving is None else bool(moving[t] > 0.5),
                None if arm_positions is None else arm_positions[t],
            )
        )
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
    threshold: float = 0.0,
    feature_set: str = "pressure",
) -> LogisticModel:
    """Fit a class-balanced logistic regression (scikit-learn, L-BFGS) on standardised
    features: mean class-weighted log-loss + ``l2`` / 2 |w|^2."""
    from sklearn.linear_model import LogisticRegression

    y, mean, std, z, w_sample = _prepare(x, y, "train_logistic")
    fit = LogisticRegression(C=1.0 / (l2 * len(y)), max_iter=1000)
    fit.fit(z, y > 0.5, sample_weight=w_sample)
    w, b = fit.coef_[0].astype(float), float(fit.intercept_[0])
    names = learned_feature_names(history, feature_set)
    return LogisticModel(mean, std, w, b, threshold, history, names, feature_set=feature_set)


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
    feature_set: str = "pressure",
) -> LogisticModel:
    """Fit a class-balanced one-hidden-layer (tanh) classifier with scikit-learn's
    ``MLPClassifier`` (Adam, full batch, ``epochs`` iterations; mean class-weighted log-loss
    + ``l2`` / 2 |W|^2, as sklearn's ``alpha`` is per sample); the result runs in numpy."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.neural_network import MLPClassifier

    y, mean, std, z, w_sample = _prepare(x, y, "train_mlp")
    fit = MLPClassifier(
        hidden_layer_sizes=(hidden,), activation="tanh", solver="adam", alpha=l2 * len(y),
        batch_size=len(y), learning_rate_init=learning_rate, max_iter=epochs, shuffle=False,
        random_state=seed, tol=0.0, n_iter_no_change=epochs + 1,
    )  # fmt: skip
    with warnings.catch_warnings():  # a fixed number of epochs, as intended
        warnings.simplefilter("ignore", ConvergenceWarning)
        fit.fit(z, y > 0.5, sample_weight=w_sample)
    (w1, w2), (b1, b2) = fit.coefs_, fit.intercepts_
    return LogisticModel(
        mean, std, w2[:, 0].astype(float), float(b2[0]), threshold, history,
        learned_feature_names(history, feature_set), w1.astype(float), b1.astype(float),
        feature_set,
    )  # fmt: skip
