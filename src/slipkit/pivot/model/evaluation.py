"""How good are the predictions? Per-horizon errors of the model next to two baselines.

Both baselines use only what a controller has: an angle estimate from touch (the
stripe-template estimate of the two 4x7 images plus ``a``, tracked through the
demonstration from its known 10-degree start):

* ``no_change``: the current estimated angle persists for all 20 steps;
* ``constant_velocity``: the estimated angle extrapolated with its velocity over the last
  ``velocity_window`` steps.

Errors are computed on the same samples for every method, against the labels the model
was trained on and against the true angle.
"""

from __future__ import annotations

import numpy as np

from slipkit.pivot.control.estimation import StripeTemplateMatcher, TactileAngleTracker
from slipkit.pivot.data.dataset import Samples
from slipkit.pivot.data.lerobot import DatasetEpisode

__all__ = ["touch_angle_estimates", "baseline_predictions", "horizon_errors", "compare"]


def touch_angle_estimates(
    episodes: list[DatasetEpisode], initial_deg: float
) -> dict[int, np.ndarray]:
    """Per episode: the touch-only angle estimate at every frame."""
    matcher = StripeTemplateMatcher()
    out = {}
    for ep in episodes:
        tracker = TactileAngleTracker(initial_deg, estimator=matcher)
        static = ep.arrays["observation.tactile.static"].reshape(len(ep), 2, 7, 4)
        a = ep.arrays["observation.ee_angle"].reshape(-1)
        out[ep.index] = np.array(
            [tracker.update(static[t], a[t]) for t in range(len(ep))], np.float32
        )
    return out


def baseline_predictions(
    samples: Samples, estimates: dict[int, np.ndarray], horizon: int, velocity_window: int = 3
) -> dict[str, np.ndarray]:
    est = np.array([estimates[e][f] for e, f in zip(samples.episode, samples.frame, strict=True)])
    prev = np.array(
        [
            estimates[e][max(f - velocity_window, 0)]
            for e, f in zip(samples.episode, samples.frame, strict=True)
        ]
    )
    steps = np.maximum(np.minimum(samples.frame, velocity_window), 1)
    vel = (est - prev) / steps
    k = np.arange(1, horizon + 1)[None, :]
    return {
        "no_change": np.repeat(est[:, None], horizon, axis=1),
        "constant_velocity": est[:, None] + vel[:, None] * k,
    }


def horizon_errors(pred: np.ndarray, target: np.ndarray) -> dict[str, list[float]]:
    err = pred - target
    return {
        "rmse_deg": np.sqrt(np.mean(err**2, axis=0)).tolist(),
        "mae_deg": np.mean(np.abs(err), axis=0).tolist(),
    }


def compare(
    model_pred: np.ndarray, samples: Samples, estimates: dict[int, np.ndarray], horizon: int
) -> dict:
    """Errors per horizon step of the model and both baselines, vs labels and vs truth."""
    preds = {"model": model_pred, **baseline_predictions(samples, estimates, horizon)}
    return {
        target_name: {name: horizon_errors(p, target) for name, p in preds.items()}
        for target_name, target in (("label", samples.y), ("true", samples.y_true))
    }


def format_table(errors: dict, target: str = "label", metric: str = "rmse_deg") -> str:
    methods = list(errors[target])
    lines = [f"{metric} per horizon step vs {target} ({', '.join(methods)})"]
    lines.append("step " + "".join(f"{m:>19s}" for m in methods))
    n = len(errors[target][methods[0]][metric])
    for k in range(n):
        lines.append(
            f"{k + 1:4d} " + "".join(f"{errors[target][m][metric][k]:19.2f}" for m in methods)
        )
    return "\n".join(lines)
