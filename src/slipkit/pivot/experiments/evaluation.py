"""Paper 000's evaluation: stop the object at target angles, and the dynamic transport task.

``slipkit evaluate --task pivot`` runs, on the same randomised trials (object, opening,
latency, noise seeds), four re-close rules side by side (open-loop timing, reactive,
the model with a fixed look-ahead, the model with an adaptive look-ahead) for objects inside
and outside the training range, and reports the final-angle errors next to the paper's
numbers. ``--task transport`` carries the object while it slips from vertical to horizontal.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slipkit.core.config import from_dict, param, to_dict, validate
from slipkit.core.runs import write_json, write_text
from slipkit.pivot.control.controllers import CorrectiveConfig
from slipkit.pivot.objects import ObjectSpec

__all__ = [
    "PivotEvalConfig",
    "TransportConfig",
    "open_loop_times",
    "evaluate_pivot",
    "evaluate_transport",
]

PAPER = {"within_10_deg": 0.80, "within_5_deg": 0.50, "transport_success": 0.70}
METHODS = (
    "open_loop_timing",
    "reactive",
    "model_fixed_lookahead",
    "model_adaptive_lookahead",
    "model_corrective",
)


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
    calibration_trials: int = param(
        100, ge=3, le=10000, doc="Trials per pass that calibrate the look-ahead."
    )
    open_force_n: tuple[float, ...] = param(
        (2.0, 2.2),
        unit="N",
        gt=0.0,
        le=20.0,
        doc="Range of the slight opening. Every controller opens gently (the top of the "
        "demonstrations' 0.9-2.2 N) and the protocol opens one count more per 0.6 s until the "
        "slip starts: slower slips stop more precisely (measured 70% vs 57% within 5 deg).",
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

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class TrialSpec:
    seed: int
    object: ObjectSpec
    object_set: str
    target_deg: float
    open_force_n: float
    command_latency_s: float
    sensing_delay_steps: int
    initial_deg: float


def open_loop_times(dataset_dir, targets=None) -> tuple[list, list]:
    """Median time (s) from the opening to the label reaching each target, over demonstrations."""
    from slipkit.pivot.data.lerobot import read_dataset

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
                times.append(reached[0] * 0.01)
        out.append(float(np.median(times)) if times else math.nan)
    keep = [i for i, t in enumerate(out) if math.isfinite(t)]
    return [float(targets[i]) for i in keep], [out[i] for i in keep]


# ----------------------------------------------------------------------------- workers
_MODELS: dict[str, object] = {}


def _model(path: str):
    if path not in _MODELS:
        from slipkit.pivot.model.runtime import PredictiveModel

        _MODELS[path] = PredictiveModel(path)
    return _MODELS[path]


def _controller(method: dict, model_path: str | None):
    from slipkit.pivot.control import controllers as pc

    kind = method["kind"]
    if kind == "open_loop_timing":
        return pc.OpenLoopTiming(method["targets"], method["times"])
    if kind == "reactive":
        return pc.ReactiveClose()
    if kind == "model_fixed_lookahead":
        return pc.FixedLookahead(_model(model_path), method["steps"])
    if kind == "model_adaptive_lookahead":
        return pc.AdaptiveLookahead(_model(model_path), pc.LookaheadFit.from_dict(method["fit"]))
    if kind == "model_corrective":
        return pc.CorrectiveLookahead(
            _model(model_path),
            pc.LookaheadFit.from_dict(method["fit"]),
            from_dict(pc.CorrectiveConfig, method["config"]),
        )
    raise ValueError(kind)


def _world(world_cfg, spec: TrialSpec, arm_accel: float | None = None):
    from slipkit.pivot.world import PivotWorld

    gripper = dataclasses.replace(world_cfg.gripper, command_latency_s=spec.command_latency_s)
    arm = (
        world_cfg.arm
        if arm_accel is None
        else dataclasses.replace(world_cfg.arm, max_linear_accel_m_s2=arm_accel)
    )
    cfg = dataclasses.replace(
        world_cfg, gripper=gripper, arm=arm, sensing_delay_steps=spec.sensing_delay_steps
    )
    return PivotWorld(cfg)


def run_trial(
    world, controller, spec: TrialSpec, rest_s: float, move_to=None, trace: bool = False
) -> dict:
    """One trial. The controller sees observations only; truth is recorded for the metrics."""
    from slipkit.pivot.sensors.accelerometer import accel_angle_deg
    from slipkit.pivot.world import PivotCommand

    obs = world.reset(seed=spec.seed, ee_angle_deg=spec.initial_deg, object=spec.object)
    g = world.config.gripper
    # touch-only opening: the fingers' position at the hold is the contact position
    open_pos = int(
        round(
            obs.grip_closing + spec.open_force_n / (g.servo_stiffness_n_m * g.mm_per_count * 1e-3)
        )
    )
    controller.reset(spec.target_deg, initial_deg=10.0, open_position=open_pos)
    rows = []
    v_at_close = None
    end_time = None
    moving = False
    truncated = False
    for _ in range(2000):
        truth = world.ground_truth()
        cmd = controller.step(obs)
        if trace:
            rows.append(
                (obs.time_s, truth.angle_deg, controller.estimate_deg, float(truth.dropped))
            )
        kwargs = {}
        if cmd is not None:
            kwargs.update(grip_position=int(cmd), grip_speed=255)
            if int(cmd) == controller.protocol.close_position and controller.phase != "slip":
                # a re-close (a corrective controller may re-close more than once): the
                # trial ends rest_s after the last one, once the controller is done
                if v_at_close is None:
                    last = getattr(controller, "last_prediction", None)
                    v_at_close = None if last is None else np.asarray(last).tolist()
                end_time = obs.time_s + rest_s
        if move_to is not None and not moving and obs.time_s >= controller.protocol.hold_s:
            kwargs["ee_position_m"] = move_to  # the transport starts with the opening
            moving = True
        obs = world.step(PivotCommand(**kwargs) if kwargs else None)
        busy = getattr(controller, "busy", False)
        if truth.dropped or (end_time is not None and obs.time_s >= end_time and not busy):
            break
    else:
        truncated = True  # the 20 s step cap ended the trial, not the protocol
    truth = world.ground_truth()
    result = {
        "final_deg": truth.angle_deg,
        "error_deg": truth.angle_deg - spec.target_deg,
        "dropped": bool(truth.dropped),
        "closed_at_s": controller.t_close - controller.t_open
        if math.isfinite(controller.t_close)
        else math.nan,
        "estimate_at_close_deg": controller.angle_at_close,
        "rest_accel_deg": accel_angle_deg(obs.accelerometer_m_s2),
        "v_at_close": v_at_close,
        "extra_counts": controller.extra_counts,
        "response_delay_s": controller.response_delay_s,
        "corrections": int(getattr(controller, "corrections", 0)),
        "rest_estimates_deg": list(getattr(controller, "rest_estimates_deg", [])),
        "correction_log": list(getattr(controller, "correction_log", [])),
        "final_estimate_deg": controller.estimate_deg,
        "open_to_end_s": obs.time_s - controller.t_open,
        "truncated": truncated,
    }
    if trace:
        result["trace"] = rows
        result["t_close"] = controller.t_close
    return result


def _time_to_rest(trace_rows, t_close) -> float:
    t = np.array([r[0] for r in trace_rows])
    ang = np.array([r[1] for r in trace_rows])
    after = t >= t_close
    if not after.any():
        return math.nan
    ta, aa = t[after], ang[after]
    final = aa[-1]
    moving = np.nonzero(np.abs(aa - final) >= 1.0)[0]
    return float(ta[moving[-1] + 1] - t_close) if len(moving) and moving[-1] + 1 < len(ta) else 0.0


def pivot_task(args: tuple) -> list[dict]:
    """Executor task: every method on one trial spec (same seed, object, latency)."""
    world_cfg, spec, methods, model_path, rest_s, trace = args
    out = []
    for method in methods:
        world = _world(world_cfg, spec)
        r = run_trial(world, _controller(method, model_path), spec, rest_s, trace=True)
        r["time_to_rest_s"] = _time_to_rest(r["trace"], r["t_close"])
        if not trace:
            r.pop("trace")
        r.update(
            method=method["kind"],
            target_deg=spec.target_deg,
            object_set=spec.object_set,
            object=spec.object.name,
            seed=spec.seed,
            command_latency_s=spec.command_latency_s,
            sensing_delay_steps=spec.sensing_delay_steps,
            open_force_n=spec.open_force_n,
        )
        out.append(r)
    return out


# ----------------------------------------------------------------------------- specs
def _specs(
    cfg: PivotEvalConfig, objects: list[ObjectSpec], object_set: str, n: int, targets, salt: int
):
    rng = np.random.default_rng([cfg.seed, salt])
    specs = []
    for t in targets:
        for _ in range(n):
            specs.append(
                TrialSpec(
                    seed=int(rng.integers(2**31)),
                    object=objects[int(rng.integers(len(objects)))],
                    object_set=object_set,
                    target_deg=float(t if t is not None else rng.uniform(30.0, 170.0)),
                    open_force_n=float(rng.uniform(*cfg.open_force_n)),
                    command_latency_s=float(rng.uniform(*cfg.command_latency_s))
                    + cfg.compute_latency_s,
                    sensing_delay_steps=int(
                        rng.integers(cfg.sensing_delay_steps[0], cfg.sensing_delay_steps[1] + 1)
                    ),
                    initial_deg=float(
                        10.0 + rng.uniform(-cfg.initial_jitter_deg, cfg.initial_jitter_deg)
                    ),
                )
            )
    return specs


def calibrate(world_cfg, cfg: PivotEvalConfig, objects, model_path, executor, progress=print):
    """Calibrate the look-ahead of both model controllers from trials, touch-and-robot only.

    Pass 1: re-close at random moments (the model with a random fixed look-ahead of 1..20
    steps); record the prediction at the command, the loop delay the controller measured,
    and the angle where the object came to rest (its accelerometer, at rest) -> fit the
    adaptive look-ahead, and the fixed one as the median. Pass 2: run both controllers on
    new calibration trials and remove their median bias (error / predicted speed, in steps).
    Returns ``(fit, fixed_steps)``.
    """
    from slipkit.pivot.control.controllers import fit_lookahead, predicted_speed_deg_s

    specs = _specs(cfg, objects, "calibration", cfg.calibration_trials, [None], salt=1)
    rng = np.random.default_rng([cfg.seed, 2])
    tasks = [
        (
            world_cfg,
            s,
            [{"kind": "model_fixed_lookahead", "steps": float(rng.uniform(1, 20))}],
            model_path,
            cfg.rest_s,
            False,
        )
        for s in specs
    ]
    records = []
    for _, res in executor.imap_unordered(pivot_task, tasks):
        r = res[0]
        if r["v_at_close"] is not None and not r["dropped"]:
            records.append(
                (np.asarray(r["v_at_close"]), r["rest_accel_deg"], r["response_delay_s"])
            )
    fit = fit_lookahead(records)
    fixed = fit.fixed_steps
    # pass 2: the remaining error of each controller, measured by the robot (accelerometer at
    # rest) and converted to steps of look-ahead; the fixed controller gets its median (it
    # stays one number, as in the paper), the adaptive one a smooth function of the target
    specs2 = _specs(cfg, objects, "calibration", cfg.calibration_trials, [None], salt=3)
    methods = [
        {"kind": "model_fixed_lookahead", "steps": fixed},
        {"kind": "model_adaptive_lookahead", "fit": dataclasses.asdict(fit)},
    ]
    shifts: dict[str, list] = {m["kind"]: [] for m in methods}
    tasks = [(world_cfg, s, methods, model_path, cfg.rest_s, False) for s in specs2]
    for _, res in executor.imap_unordered(pivot_task, tasks):
        for r in res:
            if r["v_at_close"] is None or r["dropped"]:
                continue
            speed = max(predicted_speed_deg_s(np.asarray(r["v_at_close"])), 20.0)
            # overshoot (rest past the target) -> look further ahead, i.e. close earlier
            shift = (r["rest_accel_deg"] - r["target_deg"]) / (speed * 0.01)
            shifts[r["method"]].append((r["target_deg"], float(np.clip(shift, -10.0, 10.0))))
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
    fit = dataclasses.replace(fit, fixed_steps=fixed)
    progress(
        f"[evaluate] look-ahead calibrated on {fit.n_trials} + {len(specs2)} trials: adaptive "
        f"{fit.intercept_steps:.1f} steps + {fit.slope_steps_per_deg_s * 100:.2f} per 100 deg/s of "
        f"predicted speed + {fit.delay_steps_per_s * 0.01:.2f} per 10 ms of measured loop delay; "
        f"fixed {fixed:.1f} steps"
    )
    return fit


def _summarise(results: list[dict]) -> dict:
    err = np.array([abs(r["error_deg"]) if not r["dropped"] else 1e9 for r in results])
    finite = err[err < 1e9]
    rest = np.array([r["time_to_rest_s"] for r in results if not r["dropped"]])
    open_rest = np.array(
        [r["closed_at_s"] + r["time_to_rest_s"] for r in results if not r["dropped"]]
    )
    corr = np.array([r.get("corrections", 0) for r in results])
    return {
        "trials": len(results),
        "mean_abs_error_deg": float(finite.mean()) if len(finite) else math.nan,
        "median_abs_error_deg": float(np.median(err)) if len(err) else math.nan,
        "p90_abs_error_deg": float(np.percentile(err, 90)) if len(err) else math.nan,
        "within_5_deg": float(np.mean(err <= 5.0)),
        "within_10_deg": float(np.mean(err <= 10.0)),
        "drops": int(sum(r["dropped"] for r in results)),
        "truncated": int(sum(bool(r.get("truncated")) for r in results)),
        "median_time_to_rest_s": float(np.median(rest)) if len(rest) else math.nan,
        "median_open_to_rest_s": float(np.median(open_rest)) if len(open_rest) else math.nan,
        "mean_corrections": float(np.mean(corr)) if len(corr) else 0.0,
        "corrected_share": float(np.mean(corr > 0)) if len(corr) else 0.0,
    }


def evaluate_pivot(
    world_cfg,
    cfg: PivotEvalConfig,
    model_path,
    dataset_dir,
    object_sets: dict[str, list],
    out_dir,
    executor_cfg=None,
    progress=print,
) -> dict:
    from slipkit.core.executor import make_executor

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    targets, times = open_loop_times(dataset_dir)
    t0 = time.perf_counter()
    with make_executor(executor_cfg) as ex:
        fit = calibrate(world_cfg, cfg, object_sets["in_range"], str(model_path), ex, progress)
        methods = [
            {"kind": "open_loop_timing", "targets": targets, "times": times},
            {"kind": "reactive"},
            {"kind": "model_fixed_lookahead", "steps": fit.fixed_steps},
            {"kind": "model_adaptive_lookahead", "fit": dataclasses.asdict(fit)},
            {
                "kind": "model_corrective",
                "fit": dataclasses.asdict(fit),
                "config": to_dict(cfg.corrective),
            },
        ]
        write_json(out / "controllers.json", {"methods": methods})
        tasks = []
        for salt, (set_name, objs) in enumerate(object_sets.items(), start=10):
            for k, spec in enumerate(
                _specs(cfg, objs, set_name, cfg.trials_per_target, cfg.targets_deg, salt)
            ):
                trace = k % cfg.trials_per_target == 0  # the first trial of every target
                tasks.append((world_cfg, spec, methods, str(model_path), cfg.rest_s, trace))
        results = []
        log = (out / "trials.jsonl").open("w")
        step = max(1, len(tasks) // 10)
        for k, (_, res) in enumerate(ex.imap_unordered(pivot_task, tasks), start=1):
            for r in res:
                log.write(json.dumps({kk: vv for kk, vv in r.items() if kk != "trace"}) + "\n")
            log.flush()
            results.extend(res)
            if k % step == 0 or k == len(tasks):
                progress(
                    f"[evaluate] {k}/{len(tasks)} trials x {len(methods)} methods "
                    f"({time.perf_counter() - t0:.0f} s)"
                )
        log.close()
    summary: dict = {
        "paper": PAPER,
        "lookahead_fit": dataclasses.asdict(fit),
        "corrective": to_dict(cfg.corrective),
        "sets": {},
    }
    for set_name in object_sets:
        per = {}
        for m in METHODS:
            rs = [r for r in results if r["method"] == m and r["object_set"] == set_name]
            per[m] = {
                "overall": _summarise(rs),
                "per_target": {
                    str(t): _summarise([r for r in rs if r["target_deg"] == t])
                    for t in cfg.targets_deg
                },
            }
        summary["sets"][set_name] = per
    write_json(out / "pivot_summary.json", summary)
    _plots(results, cfg, out)
    text = format_pivot_table(summary)
    write_text(out / "pivot_table.md", text)
    progress(text)
    return summary


def _deg(x: float) -> str:
    return "drop" if x >= 1e8 else f"{x:.1f}"


def format_pivot_table(summary: dict) -> str:
    lines = []
    for set_name, per in summary["sets"].items():
        lines.append(f"\n**Objects {set_name.replace('_', ' ')}**\n")
        lines.append(
            "| method | within +-5 deg | within +-10 deg | mean / median / p90 abs error (deg) | drops "
            "| time to rest after the (first) re-close (s) | opening to rest (s) | corrections: mean (share of trials) |"
        )
        lines.append("|---|---|---|---|---|---|---|---|")
        lines.append(
            f"| paper (DPM, real robot) | {PAPER['within_5_deg']:.0%} | {PAPER['within_10_deg']:.0%} | - | - | - | - | - |"
        )
        for m, d in per.items():
            o = d["overall"]
            lines.append(
                f"| {m} | {o['within_5_deg']:.0%} | {o['within_10_deg']:.0%} | {o['mean_abs_error_deg']:.1f} / "
                f"{_deg(o['median_abs_error_deg'])} / {_deg(o['p90_abs_error_deg'])} | {o['drops']}/{o['trials']} | "
                f"{o['median_time_to_rest_s']:.2f} | {o.get('median_open_to_rest_s', math.nan):.2f} | "
                f"{o.get('mean_corrections', 0.0):.2f} ({o.get('corrected_share', 0.0):.0%}) |"
            )
        lines.append("")
        lines.append(
            "| method | "
            + " | ".join(f"{t} deg: +-5 / +-10" for t in next(iter(per.values()))["per_target"])
            + " |"
        )
        lines.append("|---|" + "---|" * len(next(iter(per.values()))["per_target"]))
        for m, d in per.items():
            cells = [
                f"{v['within_5_deg']:.0%} / {v['within_10_deg']:.0%}"
                for v in d["per_target"].values()
            ]
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _plots(results, cfg: PivotEvalConfig, out: Path) -> None:
    from slipkit.pivot.plots import plt

    inr = [r for r in results if r["object_set"] == "in_range"]
    fig, axes = plt.subplots(1, len(METHODS), figsize=(4 * len(METHODS), 3.2), sharey=True)
    bins = np.arange(-40, 41, 2.5)
    for ax, m in zip(axes, METHODS, strict=True):
        e = np.clip([r["error_deg"] for r in inr if r["method"] == m and not r["dropped"]], -40, 40)
        ax.hist(e, bins=bins, color="tab:blue")
        ax.axvspan(-5, 5, color="tab:green", alpha=0.15)
        ax.set_title(m.replace("_", " "), fontsize=9)
        ax.set_xlabel("final angle - target (deg)")
    axes[0].set_ylabel("trials")
    fig.tight_layout()
    fig.savefig(out / "final_error_histograms.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for m in METHODS:
        med = [
            np.median(
                [
                    abs(r["error_deg"])
                    for r in inr
                    if r["method"] == m and r["target_deg"] == t and not r["dropped"]
                ]
                or [np.nan]
            )
            for t in cfg.targets_deg
        ]
        ax.plot(cfg.targets_deg, med, marker="o", label=m.replace("_", " "))
    ax.axhline(5, color="k", ls=":", lw=1)
    ax.set_xlabel("target (deg)")
    ax.set_ylabel("median |final error| (deg)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "error_vs_target.png", dpi=110)
    plt.close(fig)

    traced = [r for r in inr if "trace" in r]
    fig, axes = plt.subplots(1, len(METHODS), figsize=(4 * len(METHODS), 3.4), sharey=True)
    for ax, m in zip(axes, METHODS, strict=True):
        for r in [r for r in traced if r["method"] == m]:
            tr = np.array(r["trace"])
            (line,) = ax.plot(tr[:, 0], tr[:, 1], lw=1)
            if math.isfinite(r["t_close"]):
                i = int(np.searchsorted(tr[:, 0], r["t_close"]))
                ax.plot(
                    tr[min(i, len(tr) - 1), 0],
                    tr[min(i, len(tr) - 1), 1],
                    "v",
                    color=line.get_color(),
                )
            ax.axhline(r["target_deg"], color=line.get_color(), ls=":", lw=0.8)
        ax.set_title(m.replace("_", " "), fontsize=9)
        ax.set_xlabel("time (s)")
    axes[0].set_ylabel("true angle (deg); v = re-close")
    fig.tight_layout()
    fig.savefig(out / "angle_traces.png", dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------- transport
@dataclass(frozen=True)
class TransportConfig:
    """The dynamic task: carry the object while it slips from (near) vertical to horizontal.

    The arm moves the tool horizontally by ``distance_m`` towards -x (so its acceleration
    tips the bar forwards, the way the slip turns it) with a trapezoidal profile whose
    acceleration limit is drawn per trial; the gripper opens as the move starts, and the
    controller re-closes to stop the bar at 90 deg. The start is the demonstrations' (10 deg
    from vertical), so the same model applies. Success: the final angle within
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

    def __post_init__(self) -> None:
        validate(self)


def transport_task(args: tuple) -> dict:
    world_cfg, spec, accel, distance, method, model_path, rest_s = args
    world = _world(world_cfg, spec, arm_accel=accel)
    home = world_cfg.arm.home_position_m
    target = (home[0] - distance, home[1], home[2])
    r = run_trial(world, _controller(method, model_path), spec, rest_s, move_to=target)
    r.update(accel_m_s2=accel, distance_m=distance)
    return r


def evaluate_transport(
    world_cfg,
    cfg: TransportConfig,
    eval_cfg: PivotEvalConfig,
    model_path,
    fit,
    objects,
    out_dir,
    executor_cfg=None,
    progress=print,
) -> dict:
    from slipkit.core.executor import make_executor

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([cfg.seed, 99])
    specs = _specs(
        dataclasses.replace(eval_cfg, seed=cfg.seed),
        objects,
        "transport",
        cfg.trials,
        [90.0],
        salt=99,
    )
    method = {"kind": "model_adaptive_lookahead", "fit": dataclasses.asdict(fit)}
    tasks = [
        (
            world_cfg,
            s,
            float(rng.uniform(*cfg.accel_m_s2)),
            float(rng.uniform(*cfg.distance_m)),
            method,
            str(model_path),
            max(eval_cfg.rest_s, 1.0),
        )
        for s in specs
    ]
    results = []
    with make_executor(executor_cfg) as ex, (out / "transport_trials.jsonl").open("w") as log:
        for _, r in ex.imap_unordered(transport_task, tasks):
            r["success"] = (not r["dropped"]) and abs(r["error_deg"]) <= cfg.success_tol_deg
            log.write(json.dumps({k: v for k, v in r.items() if k != "v_at_close"}) + "\n")
            log.flush()
            results.append(r)
    success = float(np.mean([r["success"] for r in results]))
    err = np.array([abs(r["error_deg"]) for r in results if not r["dropped"]])
    summary = {
        "config": to_dict(cfg),
        "trials": len(results),
        "success_rate": success,
        "paper_success_rate": PAPER["transport_success"],
        "median_abs_error_deg": float(np.median(err)) if len(err) else math.nan,
        "drops": int(sum(r["dropped"] for r in results)),
    }
    write_json(out / "transport_summary.json", summary)
    progress(
        f"[transport] success {success:.0%} of {len(results)} (paper: 70%); median |error| "
        f"{summary['median_abs_error_deg']:.1f} deg, drops {summary['drops']}"
    )
    return summary


# ----------------------------------------------------------------------------- CLI tasks
def _cli_common(args):
    from slipkit.cli import executor_config
    from slipkit.core.config import ConfigError
    from slipkit.pivot.experiments.main_job import bundled_object_set
    from slipkit.pivot.objects import load_object_set
    from slipkit.pivot.world import PivotWorldConfig

    if not args.model or not Path(args.model).is_file():
        raise ConfigError(
            "--model: give a model.onnx (slipkit collect && slipkit train, or slipkit demo)"
        )
    if not (Path(args.data) / "meta" / "info.json").is_file():
        raise ConfigError(f"--data {args.data!r}: not a dataset (slipkit collect)")
    sets = {
        "in_range": bundled_object_set("pivot_in_range"),
        "out_of_range": bundled_object_set("pivot_out_of_range"),
    }
    if args.objects:
        sets = {Path(args.objects).stem: load_object_set(args.objects)}
    return PivotWorldConfig(), sets, executor_config(args)


def run_pivot_cli(args) -> int:
    from slipkit.core.runs import make_run_dir

    world_cfg, sets, ex = _cli_common(args)
    cfg = PivotEvalConfig(
        seed=args.seed, **({"trials_per_target": args.trials} if args.trials else {})
    )
    if args.quick:
        cfg = dataclasses.replace(cfg, trials_per_target=args.trials or 4, calibration_trials=16)
    run = make_run_dir(args.out, "evaluate-pivot")
    write_json(
        run / "config.json",
        {
            "evaluation": to_dict(cfg),
            "model": args.model,
            "data": args.data,
            "object_sets": {k: [to_dict(o) for o in v] for k, v in sets.items()},
        },
    )
    evaluate_pivot(world_cfg, cfg, args.model, args.data, sets, run, ex)
    print(f"run folder: {run}")
    return 0


def run_transport_cli(args) -> int:
    from slipkit.core.executor import make_executor
    from slipkit.core.runs import make_run_dir

    world_cfg, sets, ex_cfg = _cli_common(args)
    eval_cfg = PivotEvalConfig(seed=args.seed, calibration_trials=16 if args.quick else 100)
    cfg = TransportConfig(seed=args.seed, trials=args.trials or (8 if args.quick else 30))
    run = make_run_dir(args.out, "evaluate-transport")
    write_json(
        run / "config.json",
        {"transport": to_dict(cfg), "calibration": to_dict(eval_cfg), "model": args.model},
    )
    objects = next(iter(sets.values()))
    with make_executor(ex_cfg) as ex:
        fit = calibrate(world_cfg, eval_cfg, objects, str(args.model), ex)
    evaluate_transport(world_cfg, cfg, eval_cfg, args.model, fit, objects, run, ex_cfg)
    print(f"run folder: {run}")
    return 0
