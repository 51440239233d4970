"""``slipkit evaluate --task hold``: touch, slip detection and grip stabilisation (paper 001).

Protocol, per condition (object x hand orientation x disturbance):

1. **Recordings** (open loop): close until touch (the paper's rule), squeeze by a fixed
   motor travel, replay the arm's movement file (lift, hold, carry, hold; with the pull
   disturbance a force ramp on the object during the last hold). One recording per squeeze
   level, plus one in which the grip is tightened during the hold (so detectors meet the
   pressure changes a tightening causes). These give (a) the least squeeze, and grip force,
   that holds the object (the "minimum needed"; a condition no fixed grip holds is one the
   hand cannot physically hold), (b) labelled slip windows for ROC curves, and (c) the
   training data of the learned detector (alternate squeeze levels: train / test).
2. **Thresholds** of every detector are calibrated on the training recordings: the lowest
   value that raises no alarm on any quiet (non-slip) sample there.
3. **Closed loop**: every detector with the paper's grip rule (tighten while slip is
   detected), the best detector (by ROC AUC on the test recordings) with the minimal-force
   stabiliser, and an *oracle* (the true slip label, no delay) with the paper's rule: what
   the hand's motors can reach at all when reacting from a touch grip; N trials per condition, each with its own seed (sensor gains,
   noise, faults), object mass (+-15%) and grasp depth (+-5.5 mm, half a sensor pitch, so
   contacts fall on and between sensors).

Results are written as they arrive (``trials.jsonl``), so Ctrl-C keeps finished trials;
``summary.json``, ``report.md`` and the plots are written at the end (also after Ctrl-C,
from what finished).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError, from_dict, param, to_dict, validate
from slipkit.core.runs import jsonl_sink, make_run_dir, run_logged, write_json
from slipkit.hand.control.grip import make_grip
from slipkit.hand.control.slip_detection import (
    LogisticModel,
    learned_features_of_trace,
    make_detector,
    train_logistic,
    train_mlp,
)
from slipkit.hand.control.touch import TouchCloser, TouchConfig
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS, HandObjectSpec, load_hand_object_set

__all__ = ["HoldConfig", "run_trial", "run_hold", "run_cli", "trial_metrics", "roc_curve"]

_GRASP = (0, 2)
_QUIET_MARGIN_S = 0.1


@dataclass(frozen=True)
class HoldConfig:
    """The hold evaluation."""

    rolls_deg: tuple[float, ...] = param(
        (0.0, 45.0, 90.0),
        unit="deg",
        ge=-180.0,
        le=180.0,
        doc="Hand orientations (roll about the grasp axis; 0 = fingers down).",
    )
    disturbances: tuple[str, ...] = param(
        ("gravity", "pull"), choices=None, doc="gravity (lift) and/or pull (force ramp)."
    )
    trials: int = param(5, ge=1, le=1000, doc="Closed-loop trials per condition and method.")
    levels_rad: tuple[float, ...] = param(
        (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.7, 1.0),
        unit="rad",
        ge=0.0,
        le=3.0,
        doc="Fixed squeeze levels of the recordings (motor travel beyond touch).",
    )
    mass_spread: float = param(0.15, ge=0.0, le=0.5, doc="Object mass x U(1 - s, 1 + s).")
    depth_jitter_mm: float = param(
        5.5, unit="mm", ge=0.0, le=20.0, doc="Grasp depth + U(-j, j) per closed-loop trial."
    )
    held_slip_mm: float = param(
        3.0, unit="mm", gt=0.0, le=50.0, doc="A fixed grip 'holds' if the slip stays below this."
    )
    seed: int = param(0, ge=0, le=2**31 - 1, doc="Base seed.")
    slip_vibration: float = param(
        0.08,
        ge=0.0,
        le=1.0,
        doc="The world's modelled stick-slip vibration (HandWorldConfig.slip_vibration); "
        "0 removes it, to see what the detectors owe to it.",
    )
    paper_threshold_counts: float = param(
        3.0,
        unit="counts",
        ge=0.0,
        le=1000.0,
        doc="An uncalibrated low T for the paper's detector, run beside the calibrated one "
        "(the paper: lower T responds faster).",
    )
    squeeze_depth_mm: float = param(
        60.0,
        unit="mm",
        ge=10.0,
        le=120.0,
        doc="Squeeze-out study: the sphere held this far from the palm (near the proximal "
        "links' ends, its contacts beyond its equator), fingers horizontal.",
    )
    squeeze_levels_rad: tuple[float, ...] = param(
        (0.1, 0.3, 0.7, 1.0, 1.5), unit="rad", ge=0.0, le=3.0, doc="Squeeze-out study levels."
    )

    def __post_init__(self) -> None:
        validate(self)
        bad = [d for d in self.disturbances if d not in ("gravity", "pull")]
        if bad or not self.disturbances:
            raise ConfigError(
                f"disturbances = {self.disturbances!r}: allowed values are 'gravity', 'pull'"
            )


# ---------------------------------------------------------------------- one trial
def run_trial(task: dict[str, Any]) -> dict[str, Any]:
    """One trial (a module-level function, so any executor can run it)."""
    from slipkit.hand.interface import HandCommand
    from slipkit.hand.movement import lift_hold_carry
    from slipkit.hand.world import HandWorld

    obj = from_dict(HandObjectSpec, task["object"])
    obj = obj.randomised(
        np.random.default_rng(task["seed"] + 7919),
        task.get("mass_spread", 0.0),
        task.get("depth_jitter_mm", 0.0),
    )
    from slipkit.hand.world import HandWorldConfig

    world = HandWorld(HandWorldConfig(slip_vibration=task.get("slip_vibration", 0.08)))
    movement = lift_hold_carry(task["roll"])
    pull = task["disturbance"] == "pull"
    obs = world.reset(seed=task["seed"], object=obj, movement=movement, pull=pull)
    dt = world.control_dt_s
    closer = TouchCloser(TouchConfig())
    steps = 0
    while not closer.done and steps < 600:
        targets = closer.update(obs.pressure, dt)
        obs = world.step(HandCommand(motor_position_rad=tuple(targets)))
        steps += 1
    base = {k: task[k] for k in ("kind", "object_name", "roll", "disturbance", "seed")}
    base.update({k: task.get(k) for k in ("level", "ramp", "detector", "grip", "method", "split")})
    base["mass_kg"], base["grasp_depth_mm"] = obj.mass_kg, obj.grasp_depth_mm
    if not all(closer.touched.values()):
        return {**base, "touch_failed": True}
    base["touch_time_s"] = steps * dt
    targets = closer.targets.copy()
    for _ in range(25):
        obs = world.step(HandCommand(motor_position_rad=tuple(targets)))
    truth = world.ground_truth()
    base["touch_grip_n"] = float(truth.grip_force_n[list(_GRASP)].mean())
    to_sensor = truth.contact_to_sensor_mm[list(_GRASP)]
    base["contact_to_sensor_mm"] = (
        float(np.nanmean(to_sensor)) if np.isfinite(to_sensor).any() else math.nan
    )
    closed = task["kind"] == "closed"
    if not closed:
        targets[list(_GRASP)] += task["level"]
        for _ in range(40):
            obs = world.step(HandCommand(motor_position_rad=tuple(targets)))
    detector = grip = None
    oracle = closed and task["detector"] == "oracle"
    if closed:
        if not oracle:
            model = LogisticModel(**_model_from(task["model"])) if task.get("model") else None
            detector = make_detector(task["detector"], model=model)
            detector.threshold = float(task["threshold"])
        grip = make_grip(task["grip"])
        grip.reset(targets)
    obs = world.step(HandCommand(motor_position_rad=tuple(targets), play_movement=True))
    truth = world.ground_truth()
    n = int(round((movement.duration_s + 0.2) / dt))
    rec = {
        k: np.zeros(n)
        for k in ("det", "score", "label", "slip_mm", "speed", "grip", "moving", "pull", "tight")
    }
    pressures = np.zeros((n, 3, 9), dtype=np.int16)
    ramp = bool(task.get("ramp"))
    length = n
    for t in range(n):
        pressures[t] = obs.pressure
        tightening = False
        if oracle:  # the physics bound: the true slip label, without delay
            rec["det"][t] = rec["score"][t] = float(truth.slipping)
        elif closed:
            rec["det"][t] = detector.update(obs.pressure, obs.motor_load_n, grip.tightening)
            rec["score"][t] = detector.score
        if closed:
            targets = grip.update(bool(rec["det"][t]), dt)
            tightening = grip.tightening
        elif ramp and 1.2 <= t * dt < 1.5:
            targets[list(_GRASP)] += 0.01
            tightening = True
        rec["label"][t] = truth.slipping
        rec["slip_mm"][t] = truth.slip_mm
        rec["speed"][t] = truth.slip_speed_mm_s
        rec["grip"][t] = float(truth.grip_force_n[list(_GRASP)].mean())
        rec["moving"][t] = obs.arm_moving
        rec["pull"][t] = truth.pull_n
        rec["tight"][t] = tightening
        if truth.dropped:
            length = t + 1
            break
        obs = world.step(HandCommand(motor_position_rad=tuple(targets)))
        truth = world.ground_truth()
    rec = {k: v[:length] for k, v in rec.items()}
    pressures = pressures[:length]
    out = {**base, **trial_metrics(rec, dt, truth.dropped, task.get("pull_rate", 4.0))}
    out["final_targets_rad"] = targets[list(_GRASP)].tolist()
    if task.get("record"):
        out["trace"] = {k: v.astype(np.float32) for k, v in rec.items()}
        out["trace"]["pressure"] = pressures
    return out


def _model_from(d: dict) -> dict:
    hidden = d.get("hidden_weights")
    return {
        "hidden_weights": None if hidden is None else np.asarray(hidden),
        "hidden_bias": None if hidden is None else np.asarray(d["hidden_bias"]),
        "mean": np.asarray(d["mean"]),
        "std": np.asarray(d["std"]),
        "weights": np.asarray(d["weights"]),
        "bias": float(d["bias"]),
        "threshold": float(d["threshold"]),
        "history": int(d["history"]),
        "feature_names": tuple(d.get("feature_names", ())),
    }


def _model_to(m: LogisticModel) -> dict:
    out = {}
    if m.hidden_weights is not None:
        out = {"hidden_weights": m.hidden_weights.tolist(), "hidden_bias": m.hidden_bias.tolist()}
    return out | {
        "mean": m.mean.tolist(),
        "std": m.std.tolist(),
        "weights": m.weights.tolist(),
        "bias": m.bias,
        "threshold": m.threshold,
        "history": m.history,
        "feature_names": list(m.feature_names),
    }


# ---------------------------------------------------------------------- metrics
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


def grip_change_mask(tight: np.ndarray, dt: float) -> np.ndarray:
    """Samples while the controller changes the grip, and 50 ms after."""
    t = np.asarray(tight) > 0.5
    out = t.copy()
    pad = int(round(0.05 / dt))
    for i in np.flatnonzero(t):
        out[i : i + pad + 1] = True
    return out


def trial_metrics(
    rec: dict[str, np.ndarray], dt: float, dropped: bool, pull_rate: float = 4.0
) -> dict:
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
    return {
        "held": not dropped,
        "max_slip_mm": float(slip.max()) if len(slip) else 0.0,
        "final_slip_mm": float(slip[-1]) if len(slip) else 0.0,
        "n_events": len(events),
        "event_onsets_s": [a * dt for a, _ in events],
        "latencies_ms": latencies,
        "false_alarms_steady": fa_steady,
        "false_alarms_motion": fa_motion,
        "steady_s": float((steady & quiet).sum() * dt),
        "motion_s": float((moving & quiet).sum() * dt),
        "peak_grip_n": float(grip_smooth.max()) if len(grip_smooth) else 0.0,
        "final_grip_n": float(np.median(rec["grip"][-25:])) if len(rec["grip"]) else 0.0,
        "median_grip_n": float(np.median(rec["grip"])) if len(rec["grip"]) else 0.0,
        "duration_s": len(label) * dt,
    }


def roc_curve(scores: np.ndarray, positive: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(false-positive rate, true-positive rate, AUC) over every threshold."""
    order = np.argsort(-scores, kind="stable")
    s, y = scores[order], positive[order].astype(float)
    tp, fp = np.cumsum(y), np.cumsum(1 - y)
    keep = np.r_[np.flatnonzero(np.diff(s)), len(s) - 1]
    tpr = np.r_[0.0, tp[keep] / max(1.0, y.sum())]
    fpr = np.r_[0.0, fp[keep] / max(1.0, (1 - y).sum())]
    auc = float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2))
    return fpr, tpr, auc


# ---------------------------------------------------------------------- the run
def _tasks_recordings(cfg: HoldConfig, objects, levels) -> list[dict]:
    tasks = []
    for obj in objects:
        for roll in cfg.rolls_deg:
            for dist in cfg.disturbances:
                variants = [(lv, False) for lv in levels] + [(0.05, True)]
                for i, (lv, ramp) in enumerate(variants):
                    tasks.append(
                        {
                            "kind": "fixed",
                            "object": to_dict(obj),
                            "object_name": obj.name,
                            "roll": roll,
                            "disturbance": dist,
                            "seed": cfg.seed + 1000 * i + 17,
                            "level": lv,
                            "ramp": ramp,
                            "record": True,
                            "split": "train" if (i % 2 == 0) else "test",
                            "slip_vibration": cfg.slip_vibration,
                        }
                    )
    return tasks


def _run_tasks(executor, tasks, sink, label: str, out: list[dict] | None = None) -> list[dict]:
    """Run trials, appending each result to ``out`` as it arrives (kept on Ctrl-C)."""
    return run_logged(executor, run_trial, tasks, sink, label, out)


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


def _calibrate(name: str, traces: list[dict], model, dt: float, motion_per_min: float = 3.0):
    """The lowest threshold with no false alarm in steady holds and at most
    ``motion_per_min`` during arm motion, on the given (training) recordings."""
    det = make_detector(name, model=model)
    scores = [det.scores(tr["pressure"].astype(float), None, tr["tight"]) for tr in traces]
    if not traces:
        return det.threshold, scores
    quiet_scores = np.concatenate(
        [s[quiet_mask(tr["label"], tr["speed"], dt)] for s, tr in zip(scores, traces, strict=True)]
    )
    cands = np.unique(np.quantile(quiet_scores, np.linspace(0.9, 1.0, 201)))
    cands = np.concatenate([cands, [quiet_scores.max() * 1.05 + 1e-9]])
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


def run_hold(
    cfg: HoldConfig,
    objects: list[HandObjectSpec] | None = None,
    out_root: str | Path = "runs",
    executor_config=None,
    quick: bool = False,
) -> Path:
    """Run the whole evaluation; returns the run folder."""
    from slipkit.core.executor import make_executor

    objects = list(objects or DEFAULT_HAND_OBJECTS)
    run = make_run_dir(out_root, "hold" + ("-quick" if quick else ""))
    write_json(
        run / "config.json", {"hold": to_dict(cfg), "objects": [to_dict(o) for o in objects]}
    )
    sink_path = run / "trials.jsonl"
    fh = sink_path.open("a", encoding="utf-8")
    sink = jsonl_sink(fh, drop=("trace",))

    dt = 0.004
    recordings: list[dict] = []
    closed: list[dict] = []
    extra: dict[str, Any] = {}
    t_start = time.perf_counter()
    try:
        with make_executor(executor_config) as ex:
            tasks = _tasks_recordings(cfg, objects, cfg.levels_rad)
            print(f"[slipkit] hold: {len(tasks)} recordings (fixed grips) ...", flush=True)
            _run_tasks(ex, tasks, sink, "recordings", recordings)
            sphere = next((o for o in objects if o.shape == "sphere"), None)
            if sphere is not None and cfg.squeeze_levels_rad:
                far = sphere.with_(grasp_depth_mm=cfg.squeeze_depth_mm)
                squeeze_tasks = [
                    {
                        "kind": "fixed",
                        "object": to_dict(far),
                        "object_name": f"{sphere.name}@{cfg.squeeze_depth_mm:g}mm",
                        "roll": 90.0,
                        "disturbance": "gravity",
                        "seed": cfg.seed + 17,
                        "level": lv,
                        "ramp": False,
                        "split": "squeeze",
                        "slip_vibration": cfg.slip_vibration,
                    }
                    for lv in cfg.squeeze_levels_rad
                ]
                extra["squeeze"] = sorted(
                    _run_tasks(ex, squeeze_tasks, sink, "squeeze-out study"),
                    key=lambda r: r["level"],
                )
            recs = [r for r in recordings if not r.get("touch_failed")]
            minimum = _minimum_table(recs, cfg)
            extra["minimum"] = minimum
            train = [r["trace"] for r in recs if r["split"] == "train"]
            test = [r["trace"] for r in recs if r["split"] == "test"]
            model = _train(train)
            mlp = _train(train, mlp=True, epochs=150 if quick else 300)
            models = {"learned": model, "mlp": mlp}
            extra["model"] = _model_to(model)
            extra["mlp"] = _model_to(mlp)
            model.to_json(run / "learned_detector.json")
            mlp.to_json(run / "mlp_detector.json")
            thresholds, roc = {}, {}
            for name in ("threshold", "fft", "pattern", "learned", "mlp"):
                thr, _ = _calibrate(name, train, models.get(name), dt)
                thresholds[name] = thr
                _, test_scores = _calibrate(name, test, models.get(name), dt)
                pos = np.concatenate([t["label"] > 0.5 for t in test])
                quiet = np.concatenate([quiet_mask(t["label"], t["speed"], dt) for t in test])
                scores = np.concatenate(test_scores)
                keep = pos | quiet
                fpr, tpr, auc = roc_curve(scores[keep], pos[keep])
                roc[name] = {"fpr": fpr, "tpr": tpr, "auc": auc}
            best = max(("pattern", "learned", "mlp"), key=lambda n: roc[n]["auc"])
            extra.update({"thresholds": thresholds, "best": best})
            print(
                "  calibrated thresholds: "
                + ", ".join(f"{k} {v:.3g}" for k, v in thresholds.items())
            )
            extra["roc"] = {k: {"auc": v["auc"]} for k, v in roc.items()}
            print(
                "  ROC AUC on test recordings: "
                + ", ".join(f"{k} {v['auc']:.3f}" for k, v in roc.items())
                + f"; best: {best}",
                flush=True,
            )
            methods = [(d, "paper") for d in ("threshold", "fft", "pattern", "learned", "mlp")]
            methods += [(best, "minforce"), ("oracle", "paper")]
            low_t = f"threshold(T={cfg.paper_threshold_counts:g})"
            methods.append((low_t, "paper"))
            thresholds[low_t] = cfg.paper_threshold_counts
            tasks = []
            for obj in objects:
                for roll in cfg.rolls_deg:
                    for dist in cfg.disturbances:
                        for trial in range(cfg.trials):
                            for det, grip in methods:
                                tasks.append(
                                    {
                                        "kind": "closed",
                                        "object": to_dict(obj),
                                        "object_name": obj.name,
                                        "roll": roll,
                                        "disturbance": dist,
                                        "seed": cfg.seed + 100_000 + trial,
                                        "detector": det.split("(")[0],
                                        "grip": grip,
                                        "method": f"{det}+{grip}",
                                        "threshold": thresholds.get(det, 0.5),
                                        "model": extra.get(
                                            {"learned": "model", "mlp": "mlp"}.get(det, "")
                                        ),
                                        "mass_spread": cfg.mass_spread,
                                        "slip_vibration": cfg.slip_vibration,
                                        "depth_jitter_mm": cfg.depth_jitter_mm,
                                        "record": roll == cfg.rolls_deg[-1]
                                        and trial == 0
                                        and dist == cfg.disturbances[0],
                                    }
                                )
            print(f"[slipkit] hold: {len(tasks)} closed-loop trials ...", flush=True)
            _run_tasks(ex, tasks, sink, "closed loop", closed)
    finally:
        fh.close()
        if recordings:
            _finish(
                run,
                cfg,
                recordings,
                closed,
                extra,
                locals().get("roc"),
                time.perf_counter() - t_start,
            )
    print(f"run folder: {run}")
    return run


def _train(traces: list[dict], mlp: bool = False, epochs: int = 300) -> LogisticModel:
    xs, ys = [], []
    for tr in traces:
        x = learned_features_of_trace(tr["pressure"].astype(float), tr["tight"])
        q = quiet_mask(tr["label"], tr["speed"], 0.004)
        pos = tr["label"] > 0.5
        keep = pos | q
        xs.append(x[keep])
        ys.append(pos[keep])
    x, y = np.concatenate(xs), np.concatenate(ys)
    if len(np.unique(y)) < 2:
        raise ConfigError("the recordings hold no slip (or no quiet) samples to train on")
    return train_mlp(x, y, epochs=epochs) if mlp else train_logistic(x, y)


def _condition(r: dict) -> tuple:
    return (r["object_name"], r["roll"], r["disturbance"])


def _minimum_table(recs: list[dict], cfg: HoldConfig) -> dict[str, dict]:
    """Per condition: the least fixed squeeze (and its grip force) that held the object."""
    table: dict[str, dict] = {}
    by: dict[tuple, list[dict]] = {}
    for r in recs:
        if not r.get("ramp"):
            by.setdefault(_condition(r), []).append(r)
    for cond, rows in by.items():
        rows.sort(key=lambda r: r["level"])
        kept = [r for r in rows if r["held"]]
        # what no grip prevents (an edge contact letting the object pivot, the grasp settling)
        floor = min((r["max_slip_mm"] for r in kept), default=0.0)
        holding = [r for r in kept if r["max_slip_mm"] < floor + cfg.held_slip_mm]
        key = "|".join(str(c) for c in cond)
        table[key] = {
            "holdable": bool(holding),
            "unavoidable_slip_mm": floor,
            "min_level_rad": holding[0]["level"] if holding else None,
            "min_grip_n": holding[0]["median_grip_n"] if holding else None,
            "slip_by_level_mm": {f"{r['level']:g}": r["max_slip_mm"] for r in rows},
            "held_by_level": {f"{r['level']:g}": r["held"] for r in rows},
            "grip_by_level_n": {f"{r['level']:g}": r["median_grip_n"] for r in rows},
        }
    return table


def _finish(run: Path, cfg, recordings, closed, extra, roc, wall_s: float) -> None:
    try:
        from slipkit.hand.experiments.hold_report import write_report

        write_report(run, cfg, recordings, closed, extra, roc, wall_s)
    except Exception as err:  # a report must never lose the finished trials
        print(f"  report could not be written: {err}")


# ---------------------------------------------------------------------- CLI
def run_cli(args) -> int:
    from slipkit.core.executor import ExecutorConfig

    quick = bool(getattr(args, "quick", False))
    objects = list(DEFAULT_HAND_OBJECTS)
    if getattr(args, "objects", None):
        objects = load_hand_object_set(args.objects)
    kw: dict[str, Any] = {"seed": args.seed}
    if quick:
        kw.update(  # every shape, fingers horizontal, gravity: a smoke run of the whole pipeline
            rolls_deg=(90.0,),
            disturbances=("gravity",),
            trials=1,
            levels_rad=(0.0, 0.3, 0.7),
            squeeze_levels_rad=(0.3, 1.5),
        )
    if args.trials is not None:
        kw["trials"] = args.trials
    cfg = dataclasses.replace(HoldConfig(), **kw)
    ex = ExecutorConfig(
        kind=args.executor, workers=args.workers, ray_address=getattr(args, "ray_address", "")
    )
    run_hold(cfg, objects, args.out, ex, quick=quick)
    return 0
