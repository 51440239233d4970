"""Paper 000's evaluation: stop the object at target angles, and the dynamic transport task.

:func:`evaluate_pivot` runs, on the same randomised trials (object, opening, latency,
noise seeds), every controller of :data:`~slipkit.pivot.control.catalog.CONTROLLERS` side
by side for each object set, after calibrating the model controllers' look-ahead on the
calibration objects (:func:`calibrate`), and returns a
:class:`~slipkit.pivot.experiments.summary.PivotSummary`. :func:`evaluate_transport`
carries the object while it slips from vertical to horizontal and returns a
:class:`~slipkit.pivot.experiments.summary.TransportSummary`. Every trial goes through
:func:`~slipkit.pivot.experiments.episode.run_episode`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import ConfigError, load_mapping, param, validate
from slipkit.core.executor import make_executor
from slipkit.core.progress import progress as progress_display
from slipkit.core.render import media_or_warning
from slipkit.core.runs import TrialLog, write_json, write_text
from slipkit.pivot.control.catalog import CONTROLLER_NAMES, ControllerSpec
from slipkit.pivot.control.corrective import CorrectiveConfig
from slipkit.pivot.control.lookahead import LookaheadFit, fit_lookahead, predicted_speed_deg_s
from slipkit.pivot.control.supervisor import PivotGuardConfig
from slipkit.pivot.data.lerobot import read_dataset
from slipkit.pivot.distribution import (
    DEFAULT_DISTRIBUTION,
    TRAINING_SEED_LIMIT,
    PivotObjectDistribution,
    check_evaluation_seed,
    evaluation_objects,
    training_objects,
)
from slipkit.pivot.experiments.episode import (
    START_DEG,
    EndRules,
    TrialResult,
    TrialSpec,
    run_episode,
    trial_world,
)
from slipkit.pivot.experiments.figures import evaluation_figures
from slipkit.pivot.experiments.media import write_trial_media
from slipkit.pivot.experiments.report import pivot_tables
from slipkit.pivot.experiments.summary import (
    PAPER,
    MethodResults,
    PivotSummary,
    TransportSummary,
    TrialRecord,
    object_family,
    summarise,
)
from slipkit.pivot.feasibility import holdable
from slipkit.pivot.interface import CONTROL_DT_S
from slipkit.pivot.model.runtime import PredictiveModel
from slipkit.pivot.objects import ObjectSet, ObjectSpec

__all__ = [
    "CALIBRATION_OBJECTS",
    "PivotEvalConfig",
    "UnseenConfig",
    "stressed",
    "TransportConfig",
    "open_loop_times",
    "calibrate",
    "evaluate_pivot",
    "evaluate_transport",
    "carried_objects",
    "unseen_tasks",
]

#: the look-ahead calibration's default objects: drawn from the object distribution with a
#: training seed (never the evaluated objects)
CALIBRATION_OBJECTS = training_objects(40, seed=1)


@dataclass(frozen=True)
class PivotEvalConfig:
    """Trials of the pivot-to-angle evaluation."""

    targets_deg: tuple[float, ...] = param(
        (40.0, 70.0, 100.0, 130.0, 160.0),
        unit="deg",
        ge=15.0,
        le=175.0,
        doc="Target angles (five, spread over the slip, as in the paper's Fig. 1).",
    )
    trials_per_target: int = param(20, ge=1, le=10000, doc="Trials per target and object set.")
    random_targets_deg: tuple[float, ...] = param(
        (20.0, 170.0),
        unit="deg",
        ge=15.0,
        le=175.0,
        doc="Range of the random targets (the calibration's and the unseen-object benchmark's).",
    )
    calibration_trials: int = param(
        100, ge=3, le=10000, doc="Trials per pass that calibrate the look-ahead."
    )
    command_latency_s: tuple[float, ...] = param(
        (0.005, 0.02), unit="s", ge=0.0, le=0.2, doc="Range of the command latency."
    )
    sensing_delay_steps: tuple[int, ...] = param(
        (1, 2), ge=0, le=20, doc="Range of the sensing delay (10 ms steps)."
    )
    compute_latency_s: float = param(
        0.001,
        unit="s",
        ge=0.0,
        le=0.1,
        doc="Controller compute time (touch estimate + model), added to the command latency.",
    )
    initial_jitter_deg: float = param(
        2.0, unit="deg", ge=0.0, le=10.0, doc="Initial angle 10 +- this."
    )
    rest_s: float = param(
        0.8,
        unit="s",
        gt=0.1,
        le=10.0,
        doc="Time after the re-close before the final angle is read.",
    )
    seed: int = param(0, ge=0, doc="Trial seeds derive from it.")
    corrective: CorrectiveConfig = param(
        CorrectiveConfig(), doc="The corrective (two-stage) controller's settings."
    )
    supervisor: PivotGuardConfig = param(
        PivotGuardConfig(), doc="The safety supervisor between every controller and the gripper."
    )
    videos: int = param(
        1, ge=0, le=20, doc="Trials shown as MP4 videos per method (the first of each target)."
    )
    rerun: str = param("", doc="Log the video trials to this Rerun file (.rrd); '' = none.")

    def __post_init__(self) -> None:
        validate(self)
        lo_hi = self.random_targets_deg
        if len(lo_hi) != 2 or lo_hi[0] > lo_hi[1]:
            raise ConfigError(
                f"evaluation.random_targets_deg = {tuple(lo_hi)!r} must be a range (low, high)"
            )


@dataclass(frozen=True)
class UnseenConfig:
    """The unseen-object benchmark: objects drawn from the documented distribution with
    evaluation seeds (never a training seed), one random target each, at the default
    noise and latency and at ``stress_scales`` times both."""

    objects: int = param(40, ge=0, le=10000, doc="Objects drawn (0: no unseen-object benchmark).")
    seed: int = param(
        8 * TRAINING_SEED_LIMIT,
        ge=TRAINING_SEED_LIMIT,
        doc="The draw's seed: an evaluation seed (training seeds are below 10000). The "
        "controllers were developed on the draws of seeds 10000-70000 (their trials were "
        "read; 40000-70000 were earlier reports' or new-user checks); 80000 steered no "
        "development step and gives the reported numbers.",
    )
    trials_per_object: int = param(1, ge=1, le=100, doc="Trials (random targets) per object.")
    stress_scales: tuple[float, ...] = param(
        (1.0, 2.0),
        ge=0.0,
        le=10.0,
        doc="Conditions: sensor noise (taxels, dynamic channels, accelerometer) and latency "
        "(command, sensing, compute) times each of these; the same trials in each.",
    )
    distribution: PivotObjectDistribution = param(
        DEFAULT_DISTRIBUTION, doc="The object distribution (slipkit.pivot.distribution)."
    )
    skip_methods: tuple[str, ...] = param(
        ("open_loop_timing",),
        doc="Methods not run on the unseen objects (the open-loop timing, a fixed delay from "
        "the opening, is a row of the bundled sets only).",
    )

    def __post_init__(self) -> None:
        validate(self)
        check_evaluation_seed(self.seed, "unseen.seed")
        unknown = sorted(set(self.skip_methods) - set(CONTROLLER_NAMES))
        if unknown:
            raise ConfigError(
                f"unseen.skip_methods: {unknown} are not methods "
                f"(allowed: {', '.join(CONTROLLER_NAMES)})"
            )

    def set_name(self, scale: float) -> str:
        return "unseen" if scale == 1.0 else f"unseen_x{scale:g}"


def stressed(world_cfg, cfg: PivotEvalConfig, scale: float):
    """The world and the trial draws with sensor noise and latencies times ``scale``."""
    if scale == 1.0:
        return world_cfg, cfg
    r = dataclasses.replace
    world = r(
        world_cfg,
        tactile=r(world_cfg.tactile, noise_kpa=world_cfg.tactile.noise_kpa * scale),
        dynamic=r(world_cfg.dynamic, noise=world_cfg.dynamic.noise * scale),
        accel_noise_m_s2=world_cfg.accel_noise_m_s2 * scale,
    )
    delays = tuple(int(round(k * scale)) for k in cfg.sensing_delay_steps)
    cfg = r(
        cfg,
        command_latency_s=tuple(x * scale for x in cfg.command_latency_s),
        sensing_delay_steps=delays,
        compute_latency_s=cfg.compute_latency_s * scale,
    )
    return world, cfg


@dataclass(frozen=True)
class TransportConfig:
    """The dynamic task: carry the object while it slips from (near) vertical to horizontal.

    The arm moves the tool horizontally by ``distance_m`` towards -x (so its acceleration
    tips the bar forwards, the way the slip turns it) with a trapezoidal profile whose
    acceleration limit is drawn per trial; the move starts with the opening, and the
    controller (``controller``) stops the bar at 90 deg. Its protocol reads the arm's own
    TCP acceleration and loosens only while the arm is steady (cruise or at rest,
    :mod:`slipkit.pivot.control.arm_motion`): the opening search and the corrections hold
    their grip while the arm accelerates or decelerates. The start is the demonstrations'
    (10 deg from vertical), so the same model applies. Success: the final angle within
    ``success_tol_deg`` of horizontal and the object not dropped.
    """

    trials: int = param(30, ge=1, le=10000, doc="Trials.")
    distance_m: tuple[float, ...] = param(
        (0.2, 0.5), unit="m", gt=0.0, le=1.5, doc="Range of the move."
    )
    accel_m_s2: tuple[float, ...] = param(
        (2.0, 6.0), unit="m/s^2", gt=0.0, le=50.0, doc="Range of the arm's acceleration."
    )
    success_tol_deg: float = param(
        10.0, unit="deg", gt=0.0, le=45.0, doc="Success band around 90 deg."
    )
    seed: int = param(0, ge=0, doc="Trial seeds.")
    controller: str = param(
        "model_corrective",
        choices=("model_adaptive_lookahead", "model_corrective"),
        doc="The controller that carries the object (the corrective one with the "
        "evaluation's corrective settings).",
    )

    def __post_init__(self) -> None:
        validate(self)


def open_loop_times(dataset_dir, targets=None) -> tuple[list, list]:
    """Median time (s) from the opening to the label reaching each target, over demonstrations."""
    targets = np.arange(15.0, 180.0, 5.0) if targets is None else np.asarray(targets, float)
    _, episodes = read_dataset(dataset_dir)
    out = []
    for target in targets:
        times = []
        for ep in episodes:
            action = ep.arrays["action"].ravel()
            opened = np.nonzero(action < action[0])[0]
            lab = ep.arrays["label.accel_angle"].ravel()
            if len(opened) == 0:
                continue
            reached = np.nonzero(lab[opened[0] :] >= target)[0]
            if len(reached):
                times.append(reached[0] * CONTROL_DT_S)
        out.append(float(np.median(times)) if times else math.nan)
    keep = [i for i, t in enumerate(out) if math.isfinite(t)]
    return [float(targets[i]) for i in keep], [out[i] for i in keep]


# ----------------------------------------------------------------------------- workers
_MODELS: dict[str, PredictiveModel] = {}


def _model(path: str) -> PredictiveModel:
    if path not in _MODELS:
        _MODELS[path] = PredictiveModel(path)
    return _MODELS[path]


def _build(method: ControllerSpec, model_path: str | None):
    return method.build(_model(model_path) if method.needs_model else None)


def pivot_task(args: tuple) -> list[TrialRecord]:
    """Executor task: every method on one trial spec (same seed, object, latency)."""
    world_cfg, spec, methods, model_path, rules, trace = args
    feasible = _feasible(args)
    out = []
    for method in methods:
        world = trial_world(world_cfg, spec)
        result = run_episode(world, _build(method, model_path), spec, rules, keep_trace=trace)
        out.append(TrialRecord(method.kind, spec, result, feasible))
    return out


def transport_task(args: tuple) -> TrialRecord:
    world_cfg, spec, method, model_path, rules = args
    world = trial_world(world_cfg, spec)
    return TrialRecord(
        method.kind, spec, run_episode(world, _build(method, model_path), spec, rules)
    )


# ----------------------------------------------------------------------------- specs
def draw_specs(
    cfg: PivotEvalConfig, objects, object_set: str, n: int, targets, salt: int, cycle=False
) -> list[TrialSpec]:
    """``n`` trials per target (None: a random target in ``cfg.random_targets_deg``) drawn
    from ``cfg`` and the seed; a random object each, or (``cycle``) the objects in turn."""
    rng = np.random.default_rng([cfg.seed, salt])
    specs = []
    lo, hi = cfg.random_targets_deg
    for t in targets:
        for _ in range(n):
            pick = int(rng.integers(len(objects)))
            specs.append(
                TrialSpec(
                    seed=int(rng.integers(2**31)),
                    object=objects[len(specs) % len(objects) if cycle else pick],
                    object_set=object_set,
                    target_deg=float(t if t is not None else rng.uniform(lo, hi)),
                    open_force_n=None,  # every controller finds its opening by touch
                    command_latency_s=float(rng.uniform(*cfg.command_latency_s))
                    + cfg.compute_latency_s,
                    sensing_delay_steps=int(
                        rng.integers(cfg.sensing_delay_steps[0], cfg.sensing_delay_steps[1] + 1)
                    ),
                    initial_deg=float(
                        START_DEG + rng.uniform(-cfg.initial_jitter_deg, cfg.initial_jitter_deg)
                    ),
                )
            )
    return specs


# ----------------------------------------------------------------------------- calibration
def _logged(
    executor, fn, tasks: list, log: TrialLog | None, prefix: str, to_rows, progress=print
) -> list[dict]:
    """Run the tasks not yet in ``log`` (keys ``prefix/i``); every task's rows (``to_rows(i,
    result)``, each with its ``key``) in task order, finished ones read back from the log."""
    todo = [i for i in range(len(tasks)) if log is None or f"{prefix}/{i}" not in log]
    fresh: dict[int, list[dict]] = {}
    step = max(1, len(todo) // 5)
    t0 = time.perf_counter()
    for n, (j, res) in enumerate(executor.imap_unordered(fn, [tasks[i] for i in todo]), 1):
        if n % step == 0 or n == len(todo):
            progress(
                f"[calibrate] {prefix}: {n}/{len(todo)} trials ({time.perf_counter() - t0:.0f} s)"
            )
        i = todo[j]
        rows = to_rows(i, res)
        fresh[i] = rows
        if log is not None:
            for row in rows[1:]:
                log.append(row)
            log.append(rows[0])  # the task's marker row last: the task counts as done
    out: list[dict] = []
    for i in range(len(tasks)):
        if i in fresh:
            out.extend(fresh[i])
        else:
            marker = log.get(f"{prefix}/{i}")
            out.extend(r for r in log.rows() if r["key"].startswith(f"{prefix}/{i}/"))
            out.append(marker)
    return out


def _calibration_row(key: str, rec: TrialRecord) -> dict:
    r = rec.result
    return {
        "key": key,
        "method": rec.method,
        "target_deg": rec.spec.target_deg,
        "v_at_close": r.v_at_close,
        "rest_accel_deg": r.rest_accel_deg,
        "response_delay_s": r.response_delay_s,
        "dropped": r.dropped,
    }


def _random_lookahead_pass(world_cfg, cfg, objects, model_path, executor, log=None):
    """Pass 1: re-close at random moments (a random fixed look-ahead of 1..20 steps)."""
    specs = draw_specs(cfg, objects, "calibration", cfg.calibration_trials, [None], salt=1)
    rng = np.random.default_rng([cfg.seed, 2])
    rules = EndRules(rest_s=cfg.rest_s, supervisor=cfg.supervisor)
    tasks = [
        (
            world_cfg,
            s,
            (ControllerSpec("model_fixed_lookahead", steps=float(rng.uniform(1, 20))),),
            model_path,
            rules,
            False,
        )
        for s in specs
    ]
    rows = _logged(
        executor,
        pivot_task,
        tasks,
        log,
        "pass1",
        lambda i, res: [_calibration_row(f"pass1/{i}", res[0])],
    )
    records = [
        (np.asarray(r["v_at_close"]), r["rest_accel_deg"], r["response_delay_s"])
        for r in rows
        if r["v_at_close"] is not None and not r["dropped"]
    ]
    try:
        return fit_lookahead(records)
    except ValueError:
        raise ConfigError(
            f"evaluation.calibration_trials = {cfg.calibration_trials}: {len(records)} of the "
            "calibration trials re-closed on a prediction, and the look-ahead fit needs at "
            "least 4 (allowed 3..10000; use more trials)"
        ) from None


def _bias_pass(world_cfg, cfg, objects, model_path, executor, fit, log=None):
    """Pass 2: both model controllers on new trials; their remaining error in steps."""
    specs = draw_specs(cfg, objects, "calibration", cfg.calibration_trials, [None], salt=3)
    methods = (
        ControllerSpec("model_fixed_lookahead", steps=fit.fixed_steps),
        ControllerSpec("model_adaptive_lookahead", fit=fit),
    )
    shifts: dict[str, list] = {m.kind: [] for m in methods}
    rules = EndRules(rest_s=cfg.rest_s, supervisor=cfg.supervisor)
    tasks = [(world_cfg, s, methods, model_path, rules, False) for s in specs]

    def to_rows(i, res):
        marker = {"key": f"pass2/{i}"}
        return [marker] + [_calibration_row(f"pass2/{i}/{rec.method}", rec) for rec in res]

    for r in _logged(executor, pivot_task, tasks, log, "pass2", to_rows):
        if "method" not in r or r["v_at_close"] is None or r["dropped"]:
            continue
        speed = max(predicted_speed_deg_s(np.asarray(r["v_at_close"])), 20.0)
        # overshoot (rest past the target) -> look further ahead, i.e. close earlier
        shift = (r["rest_accel_deg"] - r["target_deg"]) / (speed * CONTROL_DT_S)
        shifts[r["method"]].append((r["target_deg"], float(np.clip(shift, -10.0, 10.0))))
    return shifts, len(specs)


def _apply_shifts(fit: LookaheadFit, shifts: dict[str, list]) -> LookaheadFit:
    fixed = fit.fixed_steps
    if shifts["model_fixed_lookahead"]:
        fixed = float(max(fixed + np.median([s for _, s in shifts["model_fixed_lookahead"]]), 0.0))
    adaptive = shifts["model_adaptive_lookahead"]
    if len(adaptive) >= 40:  # enough trials for a correction per target bin
        targets = np.array([t for t, _ in adaptive])
        values = np.array([v for _, v in adaptive])
        edges = np.quantile(targets, np.linspace(0.0, 1.0, 6))
        centres, medians = [], []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            m = (targets >= lo) & (targets <= hi)
            centres.append(float(np.median(targets[m])))
            medians.append(float(np.median(values[m])))
        fit = dataclasses.replace(fit, shift_targets_deg=tuple(centres), shift_steps=tuple(medians))
    elif adaptive:
        fit = dataclasses.replace(
            fit, intercept_steps=fit.intercept_steps + float(np.median([s for _, s in adaptive]))
        )
    return dataclasses.replace(fit, fixed_steps=fixed)


def _load_fit(path: Path) -> LookaheadFit:
    doc = load_mapping(path)
    data = doc.get("lookahead_fit")
    names = {f.name for f in dataclasses.fields(LookaheadFit)}
    if not isinstance(data, dict) or set(data) != names:
        raise ConfigError(
            f"{str(path)!r}: not a look-ahead calibration (lookahead_fit: {sorted(names)})"
        )
    try:
        values = {k: tuple(v) if isinstance(v, list) else float(v) for k, v in data.items()}
        values["n_trials"] = int(values["n_trials"])
    except (TypeError, ValueError):
        raise ConfigError(f"{str(path)!r}: lookahead_fit values must be numbers") from None
    return LookaheadFit(**values)


def calibrate(
    world_cfg, cfg: PivotEvalConfig, objects, model_path, executor, progress=print, run_dir=None
) -> LookaheadFit:
    """Calibrate the look-ahead of both model controllers from trials, touch-and-robot only.

    Pass 1: re-close at random moments; record the prediction at the command, the loop
    delay the controller measured, and the angle where the object came to rest (its
    accelerometer, at rest) -> fit the adaptive look-ahead, and the fixed one as the
    median. Pass 2: run both controllers on new calibration trials and remove their median
    bias (error / predicted speed, in steps): the fixed controller gets its median (it
    stays one number, as in the paper), the adaptive one a smooth function of the target.

    With ``run_dir`` the calibration is resumable: its trials go to
    ``calibration_trials.jsonl`` as they finish, the fit to ``calibration.json``, and a
    second call reads them instead of repeating the trials.
    """
    model_path = str(model_path)
    saved = None if run_dir is None else Path(run_dir) / "calibration.json"
    if saved is not None and saved.is_file():
        fit = _load_fit(saved)
        progress(f"[evaluate] look-ahead calibration read from {saved}")
        return fit
    log = None if run_dir is None else TrialLog(Path(run_dir) / "calibration_trials.jsonl")
    try:
        fit = _random_lookahead_pass(world_cfg, cfg, objects, model_path, executor, log)
        shifts, n2 = _bias_pass(world_cfg, cfg, objects, model_path, executor, fit, log)
    finally:
        if log is not None:
            log.close()
    fit = _apply_shifts(fit, shifts)
    if saved is not None:
        write_json(saved, {"lookahead_fit": dataclasses.asdict(fit)})
    progress(
        f"[evaluate] look-ahead calibrated on {fit.n_trials} + {n2} trials: adaptive "
        f"{fit.intercept_steps:.1f} steps + {fit.slope_steps_per_deg_s * 100:.2f} per 100 deg/s of "
        f"predicted speed + {fit.delay_steps_per_s * 0.01:.2f} per 10 ms of measured loop delay; "
        f"fixed {fit.fixed_steps:.1f} steps"
    )
    return fit


# ----------------------------------------------------------------------------- pivot
def controller_specs(dataset_dir, fit: LookaheadFit, cfg: PivotEvalConfig) -> tuple:
    """Every controller of the evaluation, calibrated, in the catalogue's order."""
    targets, times = open_loop_times(dataset_dir)
    specs = (
        ControllerSpec("open_loop_timing", targets=tuple(targets), times=tuple(times)),
        ControllerSpec("reactive"),
        ControllerSpec("model_fixed_lookahead", steps=fit.fixed_steps),
        ControllerSpec("model_adaptive_lookahead", fit=fit),
        ControllerSpec("model_corrective", fit=fit, corrective=cfg.corrective),
    )
    assert tuple(s.kind for s in specs) == CONTROLLER_NAMES
    return specs


def _result_from_row(row: dict, trace) -> TrialResult:
    names = [f.name for f in dataclasses.fields(TrialResult) if f.name != "trace"]
    result = TrialResult(**{n: row[n] for n in names if n in row})
    if trace:
        result = dataclasses.replace(result, trace=tuple(tuple(x) for x in trace))
    return result


def _missing_methods(task: tuple, k: int, log: TrialLog) -> tuple:
    """The task with only the methods whose row is not in the log yet."""
    methods = tuple(m for m in task[2] if f"{k}/{m.kind}" not in log)
    return (*task[:2], methods, *task[3:])


def run_pivot_trials(ex, tasks, out: Path, progress, label: str = "evaluate") -> list[TrialRecord]:
    """Every method on every task of :func:`pivot_task`, resumable: each (task, method) row
    goes to ``trials.jsonl`` (key ``task/method``) as it finishes, traces to
    ``traces.jsonl``; rows already in the logs are read back, not run again. The records
    come back in task order."""
    t0 = time.perf_counter()
    with TrialLog(out / "trials.jsonl") as log, TrialLog(out / "traces.jsonl") as traces:
        todo = [
            k for k, task in enumerate(tasks) if any(f"{k}/{m.kind}" not in log for m in task[2])
        ]
        if len(todo) < len(tasks):
            progress(
                f"[{label}] resuming: {len(tasks) - len(todo)}/{len(tasks)} trials already done"
            )
        fresh: dict[int, list[TrialRecord]] = {}
        step = max(1, len(todo) // 10)
        missing = [_missing_methods(tasks[k], k, log) for k in todo]
        # on a terminal a progress bar (core.progress); in logs the plain lines below
        bar = progress_display(len(tasks), f"[{label}]", len(tasks) - len(todo), "trial")
        if bar.mode != "bar":
            bar.close()
            bar = None
        for n, (j, res) in enumerate(ex.imap_unordered(pivot_task, missing), 1):
            k = todo[j]
            for r in res:
                key = f"{k}/{r.method}"
                if r.result.trace:
                    traces.append({"key": key, "trace": [list(x) for x in r.result.trace]})
                log.append({"key": key, **r.row()})
            fresh[k] = res
            if bar is not None:
                bar.update(1)
            elif n % step == 0 or n == len(todo):
                progress(
                    f"[{label}] {len(tasks) - len(todo) + n}/{len(tasks)} trials x "
                    f"{len(tasks[k][2])} methods ({time.perf_counter() - t0:.0f} s)"
                )
        if bar is not None:
            bar.close()
        records: list[TrialRecord] = []
        for k, task in enumerate(tasks):
            for m in task[2]:
                done = [r for r in fresh.get(k, []) if r.method == m.kind]
                if done:
                    records.extend(done)
                    continue
                row = log.get(f"{k}/{m.kind}")
                trace = (traces.get(row["key"]) or {}).get("trace")
                result = _result_from_row(row, trace)
                records.append(
                    TrialRecord(m.kind, task[1], result, bool(row.get("feasible", True)))
                )
    return records


_TARGET_BINS = (20.0, 50.0, 80.0, 110.0, 140.0, 175.0)


def _target_groups(records: list[TrialRecord], fixed_targets) -> dict[str, list[TrialRecord]]:
    """Records by target: each fixed target, or (random targets) by 30-degree range."""
    targets = {r.spec.target_deg for r in records}
    if targets <= set(fixed_targets):
        return {str(t): [r for r in records if r.spec.target_deg == t] for t in fixed_targets}
    out = {}
    for lo, hi in zip(_TARGET_BINS[:-1], _TARGET_BINS[1:], strict=True):
        group = [r for r in records if lo <= r.spec.target_deg < hi]
        if group:
            out[f"{lo:g}-{hi:g}"] = group
    return out


def _method_results(rs: list[TrialRecord], cfg: PivotEvalConfig) -> MethodResults:
    families = sorted({object_family(r.spec.object) for r in rs})
    return MethodResults(
        overall=summarise([r.result for r in rs]),
        per_target={
            k: summarise([r.result for r in g])
            for k, g in _target_groups(rs, cfg.targets_deg).items()
        },
        per_family={
            f: summarise([r.result for r in rs if object_family(r.spec.object) == f])
            for f in families
        },
    )


def pivot_summary(
    records: list[TrialRecord], cfg: PivotEvalConfig, fit: LookaheadFit, set_names
) -> PivotSummary:
    """Every method per object set, over the feasible trials; the infeasible ones counted."""
    sets, infeasible = {}, {}
    for set_name in set_names:
        in_set = [r for r in records if r.spec.object_set == set_name]
        first = CONTROLLER_NAMES[0]
        infeasible[set_name] = sum(1 for r in in_set if r.method == first and not r.feasible)
        sets[set_name] = {
            m: _method_results([r for r in in_set if r.method == m and r.feasible], cfg)
            for m in CONTROLLER_NAMES
        }
    return PivotSummary(PAPER, fit, cfg.corrective, sets, infeasible)


def unseen_tasks(world_cfg, cfg: PivotEvalConfig, unseen, methods, model_path, rules):
    """The unseen-object benchmark's tasks: the same draws at every stress scale."""
    if unseen is None or unseen.objects == 0:
        return [], []
    objects = evaluation_objects(unseen.objects, unseen.seed, unseen.distribution)
    n = unseen.objects * unseen.trials_per_object
    base = draw_specs(cfg, objects, "unseen", n, [None], salt=50, cycle=True)
    methods = tuple(m for m in methods if m.kind not in unseen.skip_methods)
    tasks, names = [], []
    for scale in unseen.stress_scales:
        world_s, cfg_s = stressed(world_cfg, cfg, scale)
        name = unseen.set_name(scale)
        names.append(name)
        for k, spec in enumerate(base):
            spec = dataclasses.replace(
                spec,
                object_set=name,
                command_latency_s=(spec.command_latency_s - cfg.compute_latency_s) * scale
                + cfg_s.compute_latency_s,
                sensing_delay_steps=int(round(spec.sensing_delay_steps * scale)),
            )
            trace = k < 5  # the first five trials of every condition
            tasks.append((world_s, spec, methods, str(model_path), rules, trace))
    return tasks, names


def _feasible(task) -> bool:
    world_cfg, spec = task[0], task[1]
    return holdable(spec.object, world_cfg, spec.target_deg).holdable


def evaluate_pivot(
    world_cfg,
    cfg: PivotEvalConfig,
    model_path,
    dataset_dir,
    object_sets: tuple[ObjectSet, ...],
    out_dir,
    executor_cfg=None,
    calibration_objects: tuple[ObjectSpec, ...] | None = None,
    progress=print,
    unseen: UnseenConfig | None = None,
) -> PivotSummary:
    """Calibrate on ``calibration_objects`` (default: the first set), then every controller
    on every object set at the targets, and on the unseen-object benchmark (``unseen``);
    writes trials.jsonl, pivot_summary.json, pivot_table.md, figures."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    calib = calibration_objects or object_sets[0].objects
    rules = EndRules(rest_s=cfg.rest_s, supervisor=cfg.supervisor)
    with make_executor(executor_cfg) as ex:
        fit = calibrate(world_cfg, cfg, calib, str(model_path), ex, progress, run_dir=out)
        methods = controller_specs(dataset_dir, fit, cfg)
        write_json(out / "controllers.json", {"methods": [m.record() for m in methods]})
        tasks = []
        for salt, obj_set in enumerate(object_sets, start=10):
            n = cfg.trials_per_target
            specs = draw_specs(cfg, obj_set.objects, obj_set.name, n, cfg.targets_deg, salt)
            for k, spec in enumerate(specs):
                trace = k % n == 0  # the first trial of every target
                tasks.append((world_cfg, spec, methods, str(model_path), rules, trace))
        n_fixed = len(tasks)
        extra, unseen_names = unseen_tasks(world_cfg, cfg, unseen, methods, model_path, rules)
        tasks += extra
        records = run_pivot_trials(ex, tasks, out, progress)
    names = [s.name for s in object_sets] + unseen_names
    summary = pivot_summary(records, cfg, fit, names)
    n = cfg.trials_per_target
    write_json(out / "pivot_summary.json", summary.to_json())
    shown = [(t[1], methods) for t in tasks[: n_fixed : max(1, n)][: cfg.videos]]
    media_or_warning(
        lambda: write_trial_media(world_cfg, shown, str(model_path), rules, out, cfg.rerun),
        "[evaluate] trial videos",
    )
    if extra and cfg.videos > 0:  # the unseen benchmark's first trial, every method it runs
        world_u, spec_u, methods_u = extra[0][:3]
        media_or_warning(
            lambda: write_trial_media(
                world_u, [(spec_u, methods_u)], str(model_path), rules, out / "unseen"
            ),
            "[evaluate] unseen-object trial videos",
        )
    evaluation_figures(records, cfg.targets_deg, out)
    text = pivot_tables(summary)
    write_text(out / "pivot_table.md", text)
    progress(text)
    return summary


# ----------------------------------------------------------------------------- transport
def carried_objects(world_cfg, unseen: UnseenConfig) -> tuple[ObjectSpec, ...]:
    """The transport's objects: the unseen draw's that the fully closed gripper holds at
    90 deg (the validated friction law, :func:`~slipkit.pivot.feasibility.holdable`)."""
    drawn = evaluation_objects(unseen.objects, unseen.seed, unseen.distribution)
    return tuple(o for o in drawn if holdable(o, world_cfg, 90.0).holdable)


class _TransportRow:
    """The fields of a transport trial's row that its summary reads."""

    def __init__(self, row: dict) -> None:
        self.dropped = bool(row["dropped"])
        self.error_deg = float(row["error_deg"])
        # the error where slip control ended, before any wrist recovery
        slip_end = row.get("slip_final_deg")
        self.slip_error_deg = (
            self.error_deg if slip_end is None else self.error_deg + slip_end - row["final_deg"]
        )
        self.wrist_turned = int(row.get("wrist_turns", 0)) > 0


def _rate(flags: list[bool]) -> float:
    """The share of true flags (NaN when no trial counts: every object infeasible)."""
    return float(np.mean(flags)) if flags else math.nan


def evaluate_transport(
    world_cfg,
    cfg: TransportConfig,
    eval_cfg: PivotEvalConfig,
    model_path,
    fit: LookaheadFit,
    objects,
    out_dir,
    executor_cfg=None,
    progress=print,
) -> TransportSummary:
    """``cfg.controller`` (calibrated ``fit``; the corrective one with ``eval_cfg.corrective``)
    stops the carried bar at 90 deg; writes ``transport_trials.jsonl`` (resumable) and
    ``transport_summary.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([cfg.seed, 99])
    specs = draw_specs(
        dataclasses.replace(eval_cfg, seed=cfg.seed), objects, "transport", cfg.trials, [90.0], 99
    )
    corrective = eval_cfg.corrective if cfg.controller == "model_corrective" else None
    method = ControllerSpec(cfg.controller, fit=fit, corrective=corrective)
    rules = EndRules(rest_s=max(eval_cfg.rest_s, 1.0), supervisor=eval_cfg.supervisor)
    tasks = []
    for s in specs:
        accel, distance = float(rng.uniform(*cfg.accel_m_s2)), float(rng.uniform(*cfg.distance_m))
        s = dataclasses.replace(s, arm_accel_m_s2=accel, move_distance_m=distance)
        tasks.append((world_cfg, s, method, str(model_path), rules))
    rows: dict[int, dict] = {}
    with make_executor(executor_cfg) as ex, TrialLog(out / "transport_trials.jsonl") as log:
        todo = [k for k in range(len(tasks)) if str(k) not in log]
        rows.update({k: log.get(str(k)) for k in range(len(tasks)) if str(k) in log})
        for j, rec in ex.imap_unordered(transport_task, [tasks[k] for k in todo]):
            r = rec.result
            success = (not r.dropped) and abs(r.error_deg) <= cfg.success_tol_deg
            row = {"key": str(todo[j]), **r.record(), "accel_m_s2": rec.spec.arm_accel_m_s2}
            row.update(distance_m=rec.spec.move_distance_m, success=success)
            # infeasible: the fully closed gripper cannot hold the object at 90 deg
            row.update(
                object=rec.spec.object.name,
                feasible=holdable(rec.spec.object, world_cfg, 90.0).holdable,
            )
            for key in ("v_at_close", "t_close", "time_to_rest_s"):
                row.pop(key)
            log.append(row)
            rows[todo[j]] = row
    # trials the closed gripper cannot hold at 90 deg are reported apart, never counted
    results = [
        (_TransportRow(rows[k]), rows[k]["success"])
        for k in sorted(rows)
        if rows[k].get("feasible", True)
    ]
    err = np.array([abs(r.error_deg) for r, _ in results if not r.dropped])
    summary = TransportSummary(
        config=cfg,
        trials=len(results),
        infeasible=len(rows) - len(results),
        success_rate=_rate([ok for _, ok in results]),
        paper_success_rate=PAPER.transport_success,
        median_abs_error_deg=float(np.median(err)) if len(err) else math.nan,
        drops=int(sum(r.dropped for r, _ in results)),
        slip_success_rate=_rate(
            [not r.dropped and abs(r.slip_error_deg) <= cfg.success_tol_deg for r, _ in results]
        ),
        wrist_share=_rate([r.wrist_turned for r, _ in results]),
    )
    write_json(out / "transport_summary.json", summary.to_json())
    if not results:
        progress(
            f"[transport] no trial counts: the closed gripper holds none of the carried "
            f"objects at 90 deg ({summary.infeasible} trials left out)"
        )
        return summary
    progress(
        f"[transport] success {summary.success_rate:.0%} of {summary.trials} feasible trials "
        f"({summary.infeasible} infeasible left out; paper: "
        f"{PAPER.transport_success:.0%}); median |error| {summary.median_abs_error_deg:.1f} deg, "
        f"drops {summary.drops}; slip control alone {summary.slip_success_rate:.0%}, wrist "
        f"recovery in {summary.wrist_share:.0%}"
    )
    return summary
