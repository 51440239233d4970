"""Metrics of the hold evaluation (paper 001): slip events, quiet samples, false alarms,
latencies, ROC curves, and the detectors' threshold calibration and training on recordings.

A trial's trace is a mapping of per-sample arrays (``det``, ``score``, ``label``,
``slip_mm``, ``speed``, ``grip``, ``moving``, ``pull``, ``tight``; recordings also
``pressure``). Everything here is numpy on traces: no world, no controller loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slipkit.core.config import ConfigError
from slipkit.hand.control.slip_detection import LEARNED_DETECTORS, LogisticModel, make_detector
from slipkit.hand.learn.slip_detector import learned_features_of_trace, train_logistic, train_mlp

__all__ = [
    "HoldMetrics",
    "slip_events",
    "quiet_mask",
    "grip_change_mask",
    "slip_positives",
    "calls_without_slip",
    "trial_metrics",
    "roc_curve",
    "calibrate_detector",
    "train_detector",
    "training_negatives",
    "NEGATIVES",
    "MOTOR_FEATURE_SETS",
]

_QUIET_MARGIN_S = 0.1


def slip_events(label: np.ndarray, slip_mm: np.ndarray, dt: float) -> list[tuple[int, int]]:
    """True slip events (onset, end) : runs of the slip label, gaps under 40 ms merged,
    kept when the object moved at least 0.5 mm during the run."""
    idx = np.flatnonzero(label > 0.5)
    if idx.size == 0:
        return []
    gap = max(1, int(round(0.04 / dt)))
    runs, start, prev = [], idx[0], idx[0]
    for i in idx[1:]:
        if i - prev > gap:
            runs.append((start, prev))
            start = i
        prev = i
    runs.append((start, prev))
    out = []
    for a, b in runs:
        lo, hi = max(0, a - 1), min(len(slip_mm) - 1, b + 1)
        if np.ptp(slip_mm[lo : hi + 1]) >= 0.5:
            out.append((int(a), int(b)))
    return out


def quiet_mask(label: np.ndarray, speed_mm_s: np.ndarray, dt: float) -> np.ndarray:
    """Samples at least 100 ms away from any true slip (label) and at least 40 ms away from
    any creep (object speed in the hand of 1.5 mm/s or more): the negatives of false-alarm
    counts and ROC curves."""
    m = len(label)
    quiet = np.ones(m, dtype=bool)
    pad = int(round(_QUIET_MARGIN_S / dt))
    for i in np.flatnonzero(label > 0.5):
        quiet[max(0, i - pad) : i + 2 * pad + 1] = False
    creep_pad = int(round(0.04 / dt))
    for i in np.flatnonzero(np.asarray(speed_mm_s) >= 1.5):
        quiet[max(0, i - creep_pad) : i + creep_pad + 1] = False
    return quiet


def slip_positives(label: np.ndarray, slip_mm: np.ndarray, dt: float) -> np.ndarray:
    """The training positives: labelled samples of slip events whose object moved a net
    0.5 mm or more in the hand (an elastic oscillation under an inertial load, labelled
    where its speed passes the slip speed but returning to where it was, is neither a
    positive nor a quiet negative)."""
    out = np.zeros(len(label), dtype=bool)
    lab = np.asarray(label) > 0.5
    for a, b in slip_events(label, slip_mm, dt):
        lo, hi = max(0, a - 1), min(len(slip_mm) - 1, b + 1)
        if abs(float(slip_mm[hi]) - float(slip_mm[lo])) >= 0.5:
            out[a : b + 1] = lab[a : b + 1]
    return out


def grip_change_mask(tight: np.ndarray, dt: float) -> np.ndarray:
    """Samples while the controller changes the grip, and 50 ms after."""
    t = np.asarray(tight) > 0.5
    out = t.copy()
    pad = int(round(0.05 / dt))
    for i in np.flatnonzero(t):
        out[i : i + pad + 1] = True
    return out


@dataclass(frozen=True)
class HoldMetrics:
    """What one hold (a recording or a closed loop) measured, from its trace."""

    held: bool
    max_slip_mm: float
    final_slip_mm: float
    n_events: int
    event_onsets_s: list[float]
    latencies_ms: list[float]
    false_alarms_steady: int
    false_alarms_motion: int
    steady_s: float
    motion_s: float
    peak_grip_n: float
    final_grip_n: float
    median_grip_n: float
    duration_s: float
    #: a diagnostic, not a target: calls (rising edges) at least 100 ms before and 200 ms
    #: after any labelled slip sample, grip changes, creep and wobble included: what the
    #: grip rule acted on with nothing slipping (false alarms leave those windows out)
    calls_without_slip: int = 0


def calls_without_slip(label: np.ndarray, det: np.ndarray, dt: float) -> int:
    """Rising edges of the call ``det`` on samples no labelled slip is near (100 ms before it,
    200 ms after it, as in :func:`quiet_mask`), whatever the grip, the creep or the arm do."""
    far = np.ones(len(label), dtype=bool)
    pad = int(round(_QUIET_MARGIN_S / dt))
    for i in np.flatnonzero(np.asarray(label) > 0.5):
        far[max(0, i - pad) : i + 2 * pad + 1] = False
    rising = np.flatnonzero(np.diff(np.concatenate([[0.0], np.asarray(det, float)])) > 0.5)
    return int(far[rising].sum())


def trial_metrics(
    rec: dict[str, np.ndarray], dt: float, dropped: bool, pull_rate: float = 4.0
) -> HoldMetrics:
    label, slip, det = rec["label"], rec["slip_mm"], rec["det"]
    events = slip_events(label, slip, dt)
    latencies = []
    for a, b in events:
        lo = max(0, a - 2)
        hi = min(len(det), b + int(round(0.1 / dt)) + 1)
        hits = np.flatnonzero(det[lo:hi] > 0.5)
        latencies.append(float(max(0, lo + hits[0] - a) * dt * 1e3) if hits.size else math.nan)
    quiet = quiet_mask(label, rec["speed"], dt)
    rising = np.flatnonzero(np.diff(np.concatenate([[0.0], det])) > 0.5)
    moving = rec["moving"] > 0.5
    ramping = np.concatenate([[False], np.diff(rec["pull"]) > 1e-9])
    changing = grip_change_mask(rec["tight"], dt)
    steady = ~moving & ~ramping & ~changing
    fa_steady = int(sum(1 for i in rising if quiet[i] and steady[i]))
    fa_motion = int(sum(1 for i in rising if quiet[i] and moving[i]))
    k = max(1, int(round(0.02 / dt)))
    grip_smooth = (
        np.convolve(rec["grip"], np.ones(k) / k, mode="valid")
        if len(rec["grip"]) >= k
        else rec["grip"]
    )
    return HoldMetrics(
        held=not dropped,
        max_slip_mm=float(slip.max()) if len(slip) else 0.0,
        final_slip_mm=float(slip[-1]) if len(slip) else 0.0,
        n_events=len(events),
        event_onsets_s=[a * dt for a, _ in events],
        latencies_ms=latencies,
        false_alarms_steady=fa_steady,
        false_alarms_motion=fa_motion,
        steady_s=float((steady & quiet).sum() * dt),
        motion_s=float((moving & quiet).sum() * dt),
        peak_grip_n=float(grip_smooth.max()) if len(grip_smooth) else 0.0,
        final_grip_n=float(np.median(rec["grip"][-25:])) if len(rec["grip"]) else 0.0,
        median_grip_n=float(np.median(rec["grip"])) if len(rec["grip"]) else 0.0,
        duration_s=len(label) * dt,
        calls_without_slip=calls_without_slip(label, det, dt),
    )


def roc_curve(scores: np.ndarray, positive: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(false-positive rate, true-positive rate, AUC) over every threshold (scikit-learn)."""
    from sklearn import metrics

    y = np.asarray(positive) > 0.5
    fpr, tpr, _ = metrics.roc_curve(y, np.asarray(scores, float), drop_intermediate=False)
    return fpr, tpr, float(metrics.auc(fpr, tpr))


def _false_alarm_counts(scores, traces, thresholds, dt):
    """Rising edges above each threshold on quiet samples: (steady, motion) counts."""
    steady_n = np.zeros(len(thresholds))
    motion_n = np.zeros(len(thresholds))
    for s, tr in zip(scores, traces, strict=True):
        quiet = quiet_mask(tr["label"], tr["speed"], dt) & ~grip_change_mask(tr["tight"], dt)
        moving = tr["moving"] > 0.5
        above = s[None, :] > np.asarray(thresholds)[:, None]
        rising = above & ~np.concatenate(
            [np.zeros((len(thresholds), 1), bool), above[:, :-1]], axis=1
        )
        steady_n += (rising & quiet & ~moving).sum(axis=1)
        motion_n += (rising & quiet & moving).sum(axis=1)
    return steady_n, motion_n


def calibrate_detector(
    name: str, traces: list[dict], model, dt: float, motion_per_min: float = 3.0
):
    """The lowest threshold with no false alarm in steady holds and at most
    ``motion_per_min`` during arm motion, on the given (training) recordings."""
    det = make_detector(name, model=model)
    scores = [
        det.scores(
            tr["pressure"].astype(float),
            tr.get("motor_load"),
            tr["tight"],
            tr.get("motor_position"),
            tr.get("moving"),
            tr.get("arm_position"),
        )
        for tr in traces
    ]
    if not traces:
        return det.threshold, scores
    # the candidates: the scores of the samples whose alarms count (quiet, no grip change),
    # so the last one, just above their largest, raises none
    quiet_scores = np.concatenate(
        [
            s[quiet_mask(tr["label"], tr["speed"], dt) & ~grip_change_mask(tr["tight"], dt)]
            for s, tr in zip(scores, traces, strict=True)
        ]
    )
    if quiet_scores.size == 0:
        return det.threshold, scores
    cands = np.unique(np.quantile(quiet_scores, np.linspace(0.9, 1.0, 201)))
    top = quiet_scores.max()
    cands = np.concatenate([cands, [top + 1e-6 * max(1.0, abs(top))]])
    motion_min = (
        sum(
            float((quiet_mask(tr["label"], tr["speed"], dt) & (tr["moving"] > 0.5)).sum()) * dt
            for tr in traces
        )
        / 60.0
    )
    steady_n, motion_n = _false_alarm_counts(scores, traces, cands, dt)
    ok = (steady_n == 0) & (motion_n <= motion_per_min * max(motion_min, 1e-9))
    thr = float(cands[np.flatnonzero(ok)[0]]) if ok.any() else float(cands[-1])
    return thr, scores


#: per learned detector: its model (logistic or mlp) and its feature set
_LEARNED_KINDS = dict(
    zip(
        LEARNED_DETECTORS,
        (("logistic", "pressure"), ("mlp", "pressure"), ("mlp", "motor")),
        strict=True,
    )
)


#: the feature sets the motor detector (``mlp-motor``) can be trained on
MOTOR_FEATURE_SETS = ("motor", "motor-long")


def _feature_set(name: str, motor_features: str = "motor") -> str:
    """The feature set learned detector ``name`` trains on (the motor detector's: one of
    :data:`MOTOR_FEATURE_SETS`)."""
    if name not in _LEARNED_KINDS:
        known = ", ".join(LEARNED_DETECTORS)
        raise ConfigError(f"detector {name!r} is not learned; learned: {known}")
    fset = _LEARNED_KINDS[name][1]
    if fset != "motor":
        return fset
    if motor_features not in MOTOR_FEATURE_SETS:
        raise ConfigError(
            f"mlp_motor_features = {motor_features!r}: allowed values are "
            + ", ".join(MOTOR_FEATURE_SETS)
        )
    return motor_features


def _fit(name: str, x: np.ndarray, y: np.ndarray, epochs: int, fset: str) -> LogisticModel:
    """Fit learned detector ``name`` (:data:`LEARNED_DETECTORS`: the logistic model, the mlp
    on pressure features, the mlp on pressure and motor features; mlps for ``epochs``) on
    features of set ``fset``."""
    kind = _LEARNED_KINDS[name][0]
    if kind == "logistic":
        return train_logistic(x, y, feature_set=fset)
    return train_mlp(x, y, epochs=epochs, feature_set=fset)


#: which samples train the learned detectors as negatives (:func:`training_negatives`)
NEGATIVES = ("quiet", "unlabelled", "unlabelled-in-motion")


def training_negatives(tr: dict, kind: str = "quiet", dt: float = 0.004) -> np.ndarray:
    """A trace's negatives for training: ``quiet`` the quiet samples (:func:`quiet_mask`);
    ``unlabelled`` also every sample the slip label does not mark, except within 100 ms of a
    positive (an object wobbling in the hand under the arm's shake at 1.5-5 mm/s, which
    the quiet samples leave out); ``unlabelled-in-motion`` those only while the arm moves."""
    if kind not in NEGATIVES:
        raise ConfigError(f"train_negatives = {kind!r}: allowed values are {', '.join(NEGATIVES)}")
    quiet = quiet_mask(tr["label"], tr["speed"], dt)
    if kind == "quiet":
        return quiet
    pos = slip_positives(tr["label"], tr["slip_mm"], dt)
    near = np.zeros(len(pos), dtype=bool)
    pad = int(round(_QUIET_MARGIN_S / dt))
    for i in np.flatnonzero(pos):
        near[max(0, i - pad) : i + pad + 1] = True
    extra = (np.asarray(tr["label"]) < 0.5) & ~near
    if kind == "unlabelled-in-motion":
        extra &= np.asarray(tr["moving"]) > 0.5
    return quiet | extra


def train_detector(
    traces: list[dict],
    name: str,
    epochs: int = 300,
    negatives: str = "quiet",
    motor_features: str = "motor",
) -> LogisticModel:
    """Learned detector ``name`` (one of :data:`LEARNED_DETECTORS`) trained on recordings'
    slip samples and their ``negatives`` (:func:`training_negatives`); the motor detector on
    feature set ``motor_features`` (:data:`MOTOR_FEATURE_SETS`)."""
    xs, ys = [], []
    fset = _feature_set(name, motor_features)
    for tr in traces:
        x = learned_features_of_trace(
            tr["pressure"].astype(float),
            tr["tight"],
            feature_set=fset,
            motor_loads=tr.get("motor_load"),
            motor_positions=tr.get("motor_position"),
            moving=tr.get("moving"),
            arm_positions=tr.get("arm_position"),
        )
        pos = slip_positives(tr["label"], tr["slip_mm"], 0.004)
        keep = pos | training_negatives(tr, negatives)
        xs.append(x[keep])
        ys.append(pos[keep])
    x, y = np.concatenate(xs), np.concatenate(ys)
    if len(np.unique(y)) < 2:
        raise ConfigError("the recordings hold no slip (or no quiet) samples to train on")
    return _fit(name, x, y, epochs, fset)
