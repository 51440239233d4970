"""``slipkit evaluate --task hold``: touch, slip detection and grip stabilisation (paper 001).

Protocol, per condition (object x hand orientation x disturbance):

1. **Recordings** (open loop): close until touch (the paper's rule), squeeze by a fixed
   motor travel, replay the arm's movement file (lift, hold, carry, hold; with the pull
   disturbance a force ramp on the object during the last hold). One recording per squeeze
   level, plus one in which the grip is tightened during the hold (so detectors meet the
   pressure changes a tightening causes). These give (a) labelled slip windows for ROC
   curves and (b) the training data of the learned detector (alternate squeeze levels:
   train / test). The same levels on each closed-loop trial's own grasp (its seed, mass
   and grasp depth) give the least squeeze, and grip force, that holds that object there
   (the "minimum needed"; a grasp no fixed grip holds is one the hand cannot physically
   hold).
2. **Thresholds** of every detector are calibrated on the training recordings: the lowest
   value that raises no alarm on any quiet (non-slip) sample there.
3. **Closed loop**: every detector with the paper's grip rule (tighten while slip is
   detected), the best detector (by ROC AUC on the test recordings) with the minimal-force
   stabiliser, and an *oracle* (the true slip label, no delay) with the paper's rule: what
   the hand's motors can reach at all when reacting from a touch grip (the trials it holds
   are the "reachable" ones), and with the stabiliser: the stabiliser's own bound, its
   final grip with perfect slip detection; N trials per condition, each with its own seed (sensor gains,
   noise, faults), object mass (+-15%) and grasp depth (+-5.5 mm, half a sensor pitch, so
   contacts fall on and between sensors).

The recordings are also written as a LeRobot v3 dataset (``recordings/``, :mod:`.hold_dataset`).
Results are written as they arrive (``trials.jsonl``), so Ctrl-C keeps finished trials;
the calibration as soon as it is done (``calibration.json``); ``summary.json``, ``report.md``
and the plots at the end (also after Ctrl-C, from what finished). ``slipkit evaluate
--resume RUN_DIR`` continues an interrupted run without repeating finished work
(:mod:`.hold_resume`). One trial: :mod:`.hold_trial`; metrics and the detectors'
calibration: :mod:`.hold_metrics`; summary and report: :mod:`.hold_report`; the task
registration: :mod:`.tasks`.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, param, to_dict, validate
from slipkit.core.executor import ExecutorConfig, make_executor
from slipkit.core.render import check_rerun_file, media_or_warning
from slipkit.core.runs import read_run_config
from slipkit.hand.control.grip import GRIP_NAMES, StabiliserConfig
from slipkit.hand.control.slip_detection import (
    DETECTOR_NAMES,
    LEARNED_DETECTORS,
    LogisticModel,
    MotionGateConfig,
)
from slipkit.hand.distribution import (
    HandDistribution,
    HandScenario,
    check_seed,
    sample_scenarios,
)
from slipkit.hand.experiments.hold_dataset import write_recordings
from slipkit.hand.experiments.hold_media import write_hold_videos
from slipkit.hand.experiments.hold_metrics import (
    MOTOR_FEATURE_SETS,
    NEGATIVES,
    calibrate_detector,
    quiet_mask,
    roc_curve,
    train_detector,
)
from slipkit.hand.experiments.hold_report import HoldRunData, minimum_table, write_report
from slipkit.hand.experiments.hold_rerun import log_hold_rerun
from slipkit.hand.experiments.hold_resume import CALIBRATION_FILE, HoldRunLog
from slipkit.hand.experiments.hold_trial import ORACLE, ClosedLoopSpec, RecordingSpec
from slipkit.hand.experiments.records import read_rows
from slipkit.hand.interface import CONTROL_DT_S
from slipkit.hand.movement import MOTIONS
from slipkit.hand.objects import DEFAULT_HAND_OBJECTS, HandObjectSpec
from slipkit.hand.world import PULL_PROFILES, DisturbanceConfig

__all__ = ["HoldConfig", "run_hold", "report_from_run"]

#: the detectors whose best (by ROC AUC) also drives the minimal-force stabiliser
_BEST_CANDIDATES = ("pattern", *LEARNED_DETECTORS)
_PAPER_GRIP, _MINFORCE_GRIP = GRIP_NAMES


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
        ("gravity", "pull"),
        choices=None,
        doc="Disturbances of given objects: gravity (the arm motion alone) and/or pull (the "
        "arm motion and the pull profile of the field pull).",
    )
    trials: int = param(
        2, ge=1, le=1000, doc="Closed-loop trials per condition and method (the old runs: 5)."
    )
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
        doc="Squeeze study: the sphere held this far from the palm, fingers horizontal (at "
        "the default depth its contacts draw it in: see the physics suite's squeeze-out law).",
    )
    squeeze_levels_rad: tuple[float, ...] = param(
        (0.1, 0.3, 0.7, 1.0, 1.5), unit="rad", ge=0.0, le=3.0, doc="Squeeze study levels."
    )
    mlp_epochs: int = param(300, ge=1, le=100_000, doc="Training epochs of the mlp detector.")
    videos: bool = param(True, doc="An MP4 of the first closed-loop trial of every method.")
    rerun: str = param(
        "", doc="Log the first closed-loop trial of every method to this Rerun file (.rrd)."
    )
    objects: tuple[HandObjectSpec, ...] = param(
        (),
        doc="The objects evaluated (an object file: one object or a set) x rolls_deg x "
        "disturbances; none: eval_scenarios drawn from the distribution (protocol general) "
        "or the four default objects (protocol objects).",
    )
    protocol: str = param(
        "general",
        choices=("general", "objects"),
        doc="general: detectors trained and calibrated on train_scenarios drawn with "
        "train_seed, evaluated on unseen objects and pulls; objects: trained, calibrated "
        "and evaluated on the same objects (the optimistic protocol of earlier reports).",
    )
    distribution: HandDistribution = param(
        HandDistribution(), doc="The object and disturbance distribution (protocol general)."
    )
    train_scenarios: int = param(
        24, ge=1, le=10000, doc="Training draws (object, roll, motion, pull) of protocol general."
    )
    eval_scenarios: int = param(
        36, ge=1, le=10000, doc="Evaluation draws when no objects are given (protocol general)."
    )
    train_seed: int = param(
        0, ge=0, le=2**31 - 1, doc="Seed of the training draws (a training seed, < 10000)."
    )
    eval_seed: int = param(
        1_000_000,
        ge=0,
        le=2**31 - 1,
        doc="Seed of the evaluation draws (an evaluation seed, >= 10000: never a training one).",
    )
    pull: DisturbanceConfig = param(
        DisturbanceConfig(),
        doc="The pull of the 'pull' disturbance of given objects (profile, peak, direction).",
    )
    motion: str = param(
        "carry", choices=tuple(MOTIONS), doc="The arm motion of given objects: carry, lift, shake."
    )
    motion_gate: MotionGateConfig = param(
        MotionGateConfig(),
        doc="The learned motor detector's gate while the arm moves (a margin over its "
        "threshold; off by default: what it trades on validation draws is in "
        "docs/hold_evaluation/general/NOTES.md).",
    )
    stabiliser: StabiliserConfig = param(
        StabiliserConfig(),
        doc="The minimal-force stabiliser of the best detector's closed loops (rates, "
        "relaxing, the least tightening per call, the feed-forward margin in arm motion).",
    )
    mlp_motor_features: str = param(
        "motor",
        choices=MOTOR_FEATURE_SETS,
        doc="The features of the learned motor detector (mlp-motor): motor (the pressure "
        "features over 16 ms, each grasping finger's motor load and position, the arm's "
        "motion) or motor-long (also each finger's net travel over 100 ms of its pressure "
        "centroid, load and motor: a slip moves on, a wobble comes back). Measured in "
        "docs/hold_evaluation/general/NOTES.md.",
    )
    train_negatives: str = param(
        "quiet",
        choices=NEGATIVES,
        doc="The learned detectors' training negatives: quiet (samples 100 ms from slip and "
        "40 ms from creep), unlabelled (also what the slip label leaves out away from slips, "
        "e.g. an object wobbling under a shake: fewer calls in motion, later ones on slips) "
        "or unlabelled-in-motion (those only while the arm moves). Measured in "
        "docs/hold_evaluation/general/NOTES.md.",
    )
    motion_false_alarms_per_min: float = param(
        0.0,
        unit="1/min",
        ge=0.0,
        le=1000.0,
        doc="Calibration: the false alarms per minute of arm motion a threshold may raise on "
        "the training recordings (none in steady holds either way; the earlier runs: 3).",
    )

    def __post_init__(self) -> None:
        validate(self)
        check_seed(self.train_seed, "train", "train_seed")
        check_seed(self.eval_seed, "eval", "eval_seed")
        bad = [d for d in self.disturbances if d not in ("gravity", "pull")]
        if bad or not self.disturbances:
            raise ConfigError(
                f"disturbances = {self.disturbances!r}: allowed values are 'gravity', 'pull'"
            )

    def check(self) -> None:
        """Before the run: the Rerun file's folder and rerun-sdk (``--rerun``)."""
        check_rerun_file(self.rerun)

    def quick(self) -> HoldConfig:
        """Every shape, fingers horizontal, gravity: a smoke run of the whole pipeline."""
        return dataclasses.replace(
            self,
            rolls_deg=(90.0,),
            disturbances=("gravity",),
            trials=1,
            levels_rad=(0.0, 0.3, 0.7),
            squeeze_levels_rad=(0.3, 1.5),
            mlp_epochs=150,
            train_scenarios=6,
            eval_scenarios=4,
        )

    def training_conditions(self) -> list[HandScenario]:
        """What the detectors are trained and calibrated on."""
        if self.protocol == "objects":
            return self.evaluation_conditions()
        return list(sample_scenarios(self.train_scenarios, self.train_seed, self.distribution))

    def evaluation_conditions(self) -> list[HandScenario]:
        """What the closed loops are evaluated on: the given objects (or the defaults of
        protocol objects) x rolls x disturbances, or evaluation draws."""
        objects = self.objects or (DEFAULT_HAND_OBJECTS if self.protocol == "objects" else ())
        if not objects:
            return list(sample_scenarios(self.eval_scenarios, self.eval_seed, self.distribution))
        return [
            HandScenario(o, roll, self.motion, None if d == "gravity" else self.pull)
            for o in objects
            for roll in self.rolls_deg
            for d in self.disturbances
        ]

    @property
    def general(self) -> bool:
        return self.protocol == "general"


def _label(cfg: HoldConfig, sc: HandScenario) -> str:
    """A condition's disturbance name: gravity or pull for given objects, the pull profile
    for drawn scenarios."""
    if cfg.objects or not cfg.general:
        return "gravity" if sc.pull is None else "pull"
    return sc.label


def _scenario_fields(cfg: HoldConfig, sc: HandScenario) -> dict:
    """The trial spec's fields that a scenario sets."""
    return {
        "object": sc.object,
        "object_name": sc.object.name,
        "roll": round(sc.roll_deg, 3),
        "disturbance": _label(cfg, sc),
        "pull": sc.pull,
        "motion": sc.motion,
        "shake_amplitude_mm": sc.shake_amplitude_mm,
        "shake_hz": sc.shake_hz,
        "slip_vibration": cfg.slip_vibration,
    }


# ---------------------------------------------------------------------- trial lists
def _recording_specs(cfg: HoldConfig) -> list[RecordingSpec]:
    """Per training condition: one recording per fixed squeeze level, plus one that
    tightens (alternately split train / test); protocol general adds recordings with the
    closed loops' own grip changes (:data:`~.hold_trial.RAMPS`). Every protocol adds each
    closed-loop trial's fixed levels on its own grasp (split ``eval``, the trial's seed,
    mass spread and depth jitter: its least holding grip, never trained on)."""
    specs = []
    variants = [(lv, False, "slow") for lv in cfg.levels_rad] + [(0.05, True, "slow")]
    if cfg.general:  # the closed loops' own grip changes, met in training, at light and firm grips
        variants += [
            (0.05, True, "fast"),
            (0.05, True, "pulses"),
            (0.7, True, "pulses"),
        ]
    for sc in cfg.training_conditions():
        for i, (lv, ramp, kind) in enumerate(variants):
            specs.append(
                RecordingSpec(
                    **_scenario_fields(cfg, sc),
                    seed=cfg.seed + 1000 * i + 17,
                    level=lv,
                    ramp=ramp,
                    ramp_kind=kind,
                    record=True,
                    split="train" if (i % 2 == 0) else "test",
                )
            )
    for sc in cfg.evaluation_conditions():  # each closed-loop trial's own object and grasp
        for trial in range(cfg.trials):
            for lv in cfg.levels_rad:
                specs.append(
                    RecordingSpec(
                        **_scenario_fields(cfg, sc),
                        seed=_trial_seed(cfg, trial),
                        level=lv,
                        split="eval",
                        mass_spread=cfg.mass_spread,
                        depth_jitter_mm=cfg.depth_jitter_mm,
                    )
                )
    return specs


def _trial_seed(cfg: HoldConfig, trial: int) -> int:
    """The seed of closed-loop trial ``trial`` of a condition (its object's mass, grasp
    depth and sensor gains), shared with that trial's least-holding-grip recordings."""
    return cfg.seed + 100_000 + trial


def _squeeze_specs(cfg: HoldConfig) -> list[RecordingSpec]:
    """The squeeze study: the (first) sphere held further out, fingers horizontal."""
    objects = [sc.object for sc in cfg.evaluation_conditions()] or list(DEFAULT_HAND_OBJECTS)
    sphere = next((o for o in objects if o.shape == "sphere" and not o.deformable), None)
    if sphere is None:
        return []
    far = sphere.with_(grasp_depth_mm=cfg.squeeze_depth_mm)
    name = f"{sphere.name}@{cfg.squeeze_depth_mm:g}mm"
    return [
        RecordingSpec(
            far,
            name,
            90.0,
            "gravity",
            cfg.seed + 17,
            level=lv,
            ramp=False,
            split="squeeze",
            slip_vibration=cfg.slip_vibration,
        )
        for lv in cfg.squeeze_levels_rad
    ]


@dataclass
class _Calibration:
    """Stage 2: the detectors' thresholds, models and ROC curves on the recordings."""

    thresholds: dict[str, float]
    models: dict[str, LogisticModel]
    roc: dict[str, dict]
    best: str


def _calibrate(cfg: HoldConfig, recordings: list[dict], run_dir: Path) -> _Calibration:
    dt = CONTROL_DT_S
    train = [r["trace"] for r in recordings if r["split"] == "train"]
    test = [r["trace"] for r in recordings if r["split"] == "test"]
    models = {
        name: train_detector(
            train, name, cfg.mlp_epochs, cfg.train_negatives, cfg.mlp_motor_features
        )
        for name in LEARNED_DETECTORS
    }
    for name, model in models.items():
        model.to_json(run_dir / f"{name}_detector.json")
    thresholds, roc = {}, {}
    pos = np.concatenate([t["label"] > 0.5 for t in test])
    quiet = np.concatenate([quiet_mask(t["label"], t["speed"], dt) for t in test])
    keep = pos | quiet
    for name in DETECTOR_NAMES:
        thresholds[name], _ = calibrate_detector(
            name, train, models.get(name), dt, cfg.motion_false_alarms_per_min
        )
        _, test_scores = calibrate_detector(name, test, models.get(name), dt)
        fpr, tpr, auc = roc_curve(np.concatenate(test_scores)[keep], pos[keep])
        roc[name] = {"fpr": fpr, "tpr": tpr, "auc": auc}
    best = max(_BEST_CANDIDATES, key=lambda n: roc[n]["auc"])
    print("  calibrated thresholds: " + ", ".join(f"{k} {v:.3g}" for k, v in thresholds.items()))
    print(
        "  ROC AUC on test recordings: "
        + ", ".join(f"{k} {v['auc']:.3f}" for k, v in roc.items())
        + f"; best: {best}",
        flush=True,
    )
    return _Calibration(thresholds, models, roc, best)


def _closed_specs(cfg: HoldConfig, cal: _Calibration) -> list[ClosedLoopSpec]:
    """Every detector with the paper's grip, the best with the stabiliser, the oracle with
    either (with the paper's grip it decides which trials are reachable; with the stabiliser
    it is the stabiliser's own bound: what its relaxing reaches when slip is known at once),
    and the paper's detector at a fixed low T."""
    methods = [(d, _PAPER_GRIP) for d in DETECTOR_NAMES]
    methods += [(cal.best, _MINFORCE_GRIP), (ORACLE, _PAPER_GRIP), (ORACLE, _MINFORCE_GRIP)]
    low_t = f"threshold(T={cfg.paper_threshold_counts:g})"
    methods.append((low_t, _PAPER_GRIP))
    cal.thresholds[low_t] = cfg.paper_threshold_counts
    specs = []
    conditions = cfg.evaluation_conditions()
    for c, sc in enumerate(conditions):
        for trial in range(cfg.trials):
            record = c == len(conditions) - 1 and trial == 0
            for det, grip in methods:
                specs.append(
                    ClosedLoopSpec(
                        **_scenario_fields(cfg, sc),
                        seed=_trial_seed(cfg, trial),
                        detector=det.split("(")[0],
                        grip=grip,
                        method=f"{det}+{grip}",
                        threshold=cal.thresholds.get(det),
                        model=cal.models.get(det),
                        gate=cfg.motion_gate,
                        grip_config=cfg.stabiliser if grip == _MINFORCE_GRIP else None,
                        mass_spread=cfg.mass_spread,
                        depth_jitter_mm=cfg.depth_jitter_mm,
                        record=record,
                    )
                )
    return specs


# ---------------------------------------------------------------------- the run
def run_hold(cfg: HoldConfig, run_dir: Path, executor_config: ExecutorConfig | None = None) -> Path:
    """Run the whole evaluation into the run folder ``run_dir`` (made by the caller; the
    folder of an interrupted run resumes: :mod:`.hold_resume`)."""
    run_dir = Path(run_dir)
    data = _run_data(cfg)
    t_start = time.perf_counter()
    with HoldRunLog(run_dir) as runlog:
        try:
            with make_executor(executor_config) as ex:
                _stages(cfg, run_dir, ex, runlog, data)
        finally:
            if data.recordings:
                data.wall_s = time.perf_counter() - t_start
                _finish(run_dir, data)
    print(f"run folder: {run_dir}")
    return run_dir


def _stages(cfg: HoldConfig, run_dir: Path, ex, runlog: HoldRunLog, data: HoldRunData) -> None:
    saved = runlog.load_calibration()  # a resumed run whose calibration had finished
    specs = _recording_specs(cfg)
    print(f"[slipkit] hold: {len(specs)} recordings (fixed grips) ...", flush=True)
    runlog.run_stage(ex, specs, "recordings", "recordings", data.recordings, saved is None)
    squeeze = _squeeze_specs(cfg) if cfg.squeeze_levels_rad else []
    if squeeze:
        rows = runlog.run_stage(ex, squeeze, "squeeze", "squeeze study", [])
        data.squeeze = sorted(rows, key=lambda r: r["level"])
    recs = [r for r in data.recordings if not r.get("touch_failed")]
    training = [r for r in recs if r["split"] in ("train", "test")]
    if saved is None:
        write_recordings(run_dir / "recordings", training, {"hold": to_dict(cfg)})  # LeRobot v3
    reference = [r for r in recs if r["split"] == "eval"]
    data.minimum = minimum_table(reference, cfg.held_slip_mm, by_seed=True)
    if saved is None:
        saved = runlog.save_calibration(_calibrate(cfg, training, run_dir))
    else:
        print(f"  calibration read from {run_dir / CALIBRATION_FILE}", flush=True)
    cal = _Calibration(**saved)
    data.thresholds, data.best, data.roc = cal.thresholds, cal.best, cal.roc
    specs = _closed_specs(cfg, cal)
    print(f"[slipkit] hold: {len(specs)} closed-loop trials ...", flush=True)
    runlog.run_stage(ex, specs, "closed", "closed loop", data.closed)
    if cfg.videos:
        media_or_warning(lambda: write_hold_videos(run_dir, specs), "[slipkit] hold: videos")
    if cfg.rerun:
        media_or_warning(lambda: log_hold_rerun(cfg.rerun, specs), "[slipkit] hold: Rerun")


def _run_data(cfg: HoldConfig) -> HoldRunData:
    """The report's axes: the orientations (drawn rolls are reported at the nearest
    nominal one) and the disturbances of the evaluation conditions."""
    labels = {_label(cfg, sc) for sc in cfg.evaluation_conditions()}
    order = ("gravity", "pull", *PULL_PROFILES)
    disturbances = tuple(d for d in order if d in labels)
    drawn = cfg.general and not cfg.objects
    rolls = cfg.distribution.rolls_deg if drawn else cfg.rolls_deg
    return HoldRunData(rolls, disturbances, cfg.trials, protocol=cfg.protocol)


def _finish(run_dir: Path, data: HoldRunData) -> None:
    try:
        write_report(run_dir, data)
    except Exception as err:  # a report must never lose the finished trials
        print(f"  report could not be written: {err}")


def report_from_run(run: str | Path) -> Path:
    """Write report.md and summary.json again from a run folder's trials.jsonl (e.g. after
    Ctrl-C, or after the report's tables changed); plots that need traces are kept."""
    run = Path(run)
    cfg = read_run_config(run, HoldConfig)
    rows = read_rows(run / "trials.jsonl")
    old = json.loads((run / "summary.json").read_text()) if (run / "summary.json").exists() else {}
    data = _run_data(cfg)
    data.squeeze = sorted(
        (r for r in rows if r.get("split") == "squeeze"), key=lambda r: r["level"]
    )
    data.recordings = [r for r in rows if r["kind"] == "fixed" and r.get("split") != "squeeze"]
    data.closed = [r for r in rows if r["kind"] == "closed"]
    data.minimum = old.get("minimum", {})
    data.thresholds = old.get("thresholds")
    data.best = old.get("best_detector")
    data.roc = {k: {"auc": v} for k, v in old.get("roc_auc", {}).items()}
    data.wall_s = old.get("wall_time_s", 0.0)
    return write_report(run, data)
