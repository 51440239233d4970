"""``slipkit evaluate --task rigidity``: rigid or deformable (paper 001, III.B and IV.C).

Protocol:

1. **Calibration** (``slipkit calibrate-rigidity``, or the first stage of the evaluation):
   the paper's classification grasp (:class:`~slipkit.hand.control.rigidity.RigidityProbe`) on
   every object of a labelled calibration set, N grasps each with their own seed (sensor
   gains and noise), object mass (+-15%) and grasp depth (+-5.5 mm: contacts on and between
   sensors). The paper's motor-load threshold ("calculated by trial-and-error") and the
   compliance threshold of the better classifier are chosen on these grasps
   (:func:`~slipkit.hand.control.rigidity.calibrate_threshold`). The grip study's two loads are
   calibrated too: for each calibration object the least motor load (of a grid) that holds
   it through the arm's movement; the fixed grip takes the largest over all objects (times a
   margin), the class-aware grip that over the deformable ones for deformable objects.
2. **Test**: the same grasp on a held-out object set (other sizes, stiffnesses, and the
   sharp-edged rigid shapes: boxes and the toy brick). Both classifiers decide on the same
   grasps; confusion matrices per shape; the compliance estimate against the truth.
3. **Grip study**: the paper's future work. Each test object is probed, then held through
   the movement (lift, hold, carry) either at the fixed load or at the load its class calls
   for; deformation (the object's compression) and the hold are measured.

Results stream to ``trials.jsonl`` as they arrive (Ctrl-C keeps finished grasps);
``calibration.json``, ``summary.json``, ``report.md`` and the plots are written at the end
(after Ctrl-C from what finished).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slipkit.core.config import ConfigError, from_dict, param, to_dict, validate
from slipkit.core.runs import jsonl_sink, make_run_dir, run_logged, write_json
from slipkit.hand.control.grip import LoadGrip, LoadGripConfig, RigidityAwareGrip
from slipkit.hand.control.rigidity import (
    FingerModel,
    PaperRigidityClassifier,
    RigidityProbe,
    RigidityProbeConfig,
    StiffnessClassifier,
    StiffnessEstimator,
    calibrate_threshold,
)
from slipkit.hand.objects import HandObjectSpec, load_hand_object_set

__all__ = [
    "RigidityConfig",
    "rigidity_trial",
    "calibrate_rigidity",
    "run_rigidity",
    "run_cli",
    "calibrate_cli",
    "confusion",
    "DEFAULT_CALIBRATION_OBJECTS",
    "DEFAULT_TEST_OBJECTS",
]

_GRASP = (0, 2)
_DATA = Path(__file__).resolve().parent.parent / "bundled"
DEFAULT_CALIBRATION_OBJECTS = _DATA / "rigidity_calibration.yaml"
DEFAULT_TEST_OBJECTS = _DATA / "rigidity_test.yaml"
#: The detection-limit sweep's shapes (the calibration set's sizes; the box of the test set).
_SWEEP_SHAPES = (
    HandObjectSpec(name="can", shape="cylinder", diameter_mm=50, length_mm=100, mass_kg=0.15),
    HandObjectSpec(name="ball", shape="sphere", diameter_mm=56, mass_kg=0.12, grasp_depth_mm=40),
    HandObjectSpec(
        name="box",
        shape="box",
        width_mm=40,
        length_mm=80,
        height_mm=60,
        mass_kg=0.14,
        grasp_depth_mm=32,
    ),
)


@dataclass(frozen=True)
class RigidityConfig:
    """The rigidity evaluation."""

    grasps: int = param(8, ge=1, le=1000, doc="Classification grasps per object.")
    hold_trials: int = param(2, ge=0, le=100, doc="Grip-study trials per test object and grip.")
    grip_loads_n: tuple[float, ...] = param(
        (6.0, 10.0, 15.0, 20.0, 25.0, 30.0),
        unit="N",
        gt=0.0,
        le=150.0,
        doc="Motor loads tried when calibrating the grip study's loads (below the 37.5 N "
        "at which the distal links curl: a curled, uneven grip shoves the object sideways "
        "when it is let go).",
    )
    grip_margin: float = param(
        1.25, ge=1.0, le=5.0, doc="Safety factor on the least load that held."
    )
    held_slip_mm: float = param(
        5.0, unit="mm", gt=0.0, le=50.0, doc="Held = not dropped and slip below this."
    )
    roll_deg: float = param(
        0.0, unit="deg", ge=-180.0, le=180.0, doc="Hand orientation (0 = fingers down)."
    )
    mass_spread: float = param(0.15, ge=0.0, le=0.5, doc="Object mass x U(1 - s, 1 + s).")
    depth_jitter_mm: float = param(
        5.5, unit="mm", ge=0.0, le=20.0, doc="Grasp depth + U(-j, j) per grasp."
    )
    sweep_kpa: tuple[float, ...] = param(
        (50.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0),
        unit="kPa",
        gt=0.0,
        le=5000.0,
        doc="Detection-limit sweep: Young's moduli of a deformable cylinder, sphere and box.",
    )
    sweep_grasps: int = param(3, ge=0, le=100, doc="Grasps per shape and modulus in the sweep.")
    seed: int = param(0, ge=0, le=2**31 - 1, doc="Base seed.")
    probe: RigidityProbeConfig = param(RigidityProbeConfig())

    def __post_init__(self) -> None:
        validate(self)


# ---------------------------------------------------------------------- one grasp
def rigidity_trial(task: dict[str, Any]) -> dict[str, Any]:
    """One grasp (a module-level function, so any executor can run it): the paper's
    classification grasp, then optionally a hold at a motor load."""
    from slipkit.hand.interface import HandCommand
    from slipkit.hand.movement import lift_hold_carry
    from slipkit.hand.world import HandWorld, HandWorldConfig, proximal_sensor_x_mm

    obj = from_dict(HandObjectSpec, task["object"])
    obj = obj.randomised(
        np.random.default_rng(task["seed"] + 4243),
        task.get("mass_spread", 0.0),
        task.get("depth_jitter_mm", 0.0),
    )
    world_cfg = HandWorldConfig()
    world = HandWorld(world_cfg)
    movement = lift_hold_carry(task.get("roll", 0.0))
    obs = world.reset(seed=task["seed"], object=obj, movement=movement)
    dt = world.control_dt_s
    probe = RigidityProbe(from_dict(RigidityProbeConfig, task.get("probe", {})))
    steps = 0
    while not probe.done and steps < 4000:
        obs = world.step(HandCommand(motor_position_rad=tuple(probe.update(obs, dt))))
        steps += 1
    truth = world.ground_truth()
    rec = probe.record
    out: dict[str, Any] = {
        k: task.get(k) for k in ("split", "object_name", "seed", "grip", "load_n", "method")
    }
    out.update(
        shape=obj.shape,
        deformable=obj.deformable,
        youngs_modulus_kpa=obj.youngs_modulus_kpa,
        true_stiffness_n_mm=obj.squeeze_stiffness_n_mm if obj.deformable else None,
        mass_kg=obj.mass_kg,
        grasp_depth_mm=obj.grasp_depth_mm,
        probe_time_s=steps * dt,
        touch_failed=bool(rec.touch_failed),
    )
    if rec.touch_failed or rec.final_load_n is None:
        out["probe_failed"] = True
        return out
    finger = FingerModel(
        pulley_radius_mm=world_cfg.finger.pulley_radius_mm,
        proximal_spring_nm_rad=world_cfg.finger.proximal_spring_nm_rad,
        distal_curl_torque_nm=world_cfg.finger.distal_spring_nm_rad
        * world_cfg.finger.distal_preload_rad,
        sensor_x_mm=tuple(
            float(x) for x in proximal_sensor_x_mm(world_cfg.finger, world_cfg.sensors.pitch_mm)
        ),
    )
    est = StiffnessEstimator(finger).estimate(rec)
    change = rec.load_change_n[list(_GRASP)]
    out.update(
        probe_failed=False,
        load_change_n=change.tolist(),
        final_load_n=rec.final_load_n[list(_GRASP)].tolist(),
        distal_curl_load_n=finger.distal_curl_torque_nm / (finger.pulley_radius_mm * 1e-3),
        paper_score_n=PaperRigidityClassifier(fingers=_GRASP).score(rec),
        motor_travel_rad=(rec.final_motor_rad - rec.initial_motor_rad)[list(_GRASP)].tolist(),
        firm_reached=all(rec.firm_reached.get(k, False) for k in _GRASP),
        compliance_mm_n=est.compliance_mm_n if math.isfinite(est.compliance_mm_n) else None,
        stiffness_estimate_n_mm=est.stiffness_n_mm if math.isfinite(est.stiffness_n_mm) else None,
        estimate_samples=est.samples,
        probe_compression_mm=float(truth.compression_mm.sum()),
    )
    if task.get("grip") is None:
        return out
    # ------------------------------------------------------------ hold at a motor load
    if task["grip"] == "class-aware":  # the class decides the grip controller's load
        clf = StiffnessClassifier(task["stiffness_threshold"], StiffnessEstimator(finger))
        # None (undecided): grip as for a rigid object
        called_deformable = clf.decide(est.compliance_mm_n)
        grip = RigidityAwareGrip(
            bool(called_deformable),
            task["rigid_load_n"],
            task["deformable_load_n"],
            LoadGripConfig(),
        )
        out["called_deformable"] = called_deformable
    else:
        grip = LoadGrip(task["load_n"], LoadGripConfig())
    load = grip.target_load_n
    out["load_n"] = float(load)
    # release the probe's squeeze back to the touch grip (the distal links uncurl), then
    # close to the grip's load and let it settle before lifting
    for k in range(int(round(1.5 / dt))):  # until the squeeze has let go (>= 0.3 s)
        obs = world.step(HandCommand(motor_position_rad=tuple(rec.touch_targets_rad)))
        if k * dt >= 0.3 and obs.motor_load_n[list(_GRASP)].max() < 0.5 * load:
            break
    grip.reset(rec.touch_targets_rad)
    for _ in range(int(round(4.0 / dt))):  # until every finger has reached the load
        obs = world.step(HandCommand(motor_position_rad=tuple(grip.update(obs.motor_load_n, dt))))
        if not grip.tightening:
            break
    for _ in range(int(round(0.2 / dt))):
        obs = world.step(HandCommand(motor_position_rad=tuple(grip.update(obs.motor_load_n, dt))))
    obs = world.step(
        HandCommand(motor_position_rad=tuple(grip.update(obs.motor_load_n, dt)), play_movement=True)
    )
    n = int(round((movement.duration_s + 0.2) / dt))
    comp, force, slip = [], [], 0.0
    truth = world.ground_truth()
    for _ in range(n):
        obs = world.step(HandCommand(motor_position_rad=tuple(grip.update(obs.motor_load_n, dt))))
        truth = world.ground_truth()
        comp.append(float(truth.compression_mm.sum()))
        force.append(float(truth.grip_force_n[list(_GRASP)].mean()))
        slip = max(slip, truth.slip_mm)
        if truth.dropped:
            break
    out.update(
        dropped=bool(truth.dropped),
        max_slip_mm=float(slip),
        held=bool(not truth.dropped and slip < task.get("held_slip_mm", 5.0)),
        hold_compression_mm=float(np.mean(comp)) if comp else 0.0,
        max_compression_mm=float(np.max(comp)) if comp else 0.0,
        hold_grip_n=float(np.median(force)) if force else 0.0,
    )
    return out


# ---------------------------------------------------------------------- metrics
def confusion(rows: list[dict], called: str) -> dict[str, Any]:
    """Confusion matrix (rows: true rigid / deformable; columns: called rigid / deformable).
    A grasp the classifier left undecided (``None``) counts as an error."""
    m = np.zeros((2, 2), dtype=int)
    undecided = 0
    for r in rows:
        if r[called] is None:
            undecided += 1
            continue
        m[int(bool(r["deformable"])), int(bool(r[called]))] += 1
    n = int(m.sum()) + undecided
    return {
        "matrix": m.tolist(),
        "n": n,
        "accuracy": float(np.trace(m) / n) if n else math.nan,
        "rigid_as_deformable": int(m[0, 1]),
        "deformable_as_rigid": int(m[1, 0]),
        "undecided": undecided,
    }


def _classify(rows: list[dict], cal: dict) -> None:
    """Both classifiers' decisions on recorded grasps, with the calibrated thresholds."""
    paper = PaperRigidityClassifier(threshold_n=cal["paper_threshold_n"], fingers=_GRASP)
    stiff = StiffnessClassifier(cal["compliance_threshold_mm_n"])
    for r in rows:
        if r.get("probe_failed"):
            continue
        r["paper_deformable"] = paper.decide(r["paper_score_n"])
        # None: too few usable samples, the classifier abstains
        r["stiffness_deformable"] = stiff.decide(r["compliance_mm_n"])


def _probe_tasks(cfg: RigidityConfig, objects, split: str, seed0: int) -> list[dict]:
    return [
        {
            "split": split,
            "object": to_dict(o),
            "object_name": o.name,
            "seed": seed0 + i,
            "roll": cfg.roll_deg,
            "mass_spread": cfg.mass_spread,
            "depth_jitter_mm": cfg.depth_jitter_mm,
            "probe": to_dict(cfg.probe),
        }
        for o in objects
        for i in range(cfg.grasps)
    ]


def _least_holding_load(rows: list[dict]) -> float | None:
    """The least load from which every larger load of the grid held too (a load that held
    once below one that failed is luck, not a grip to rely on)."""
    out = None
    for r in sorted(rows, key=lambda r: r["load_n"], reverse=True):
        if not r.get("held"):
            break
        out = r["load_n"]
    return out


def _calibrate(cfg: RigidityConfig, objects, ex, sink) -> dict:
    """Stage 1: thresholds from labelled grasps, grip loads from a load grid."""
    tasks = _probe_tasks(cfg, objects, "calibration", cfg.seed)
    print(f"[slipkit] rigidity: {len(tasks)} calibration grasps ...", flush=True)
    rows = [
        r
        for r in run_logged(ex, rigidity_trial, tasks, sink, "calibration")
        if not r.get("probe_failed")
    ]
    if not rows or len({r["deformable"] for r in rows}) < 2:
        raise ConfigError(
            "the calibration set needs rigid and deformable objects that the hand can grasp"
        )
    y = [r["deformable"] for r in rows]
    paper_thr, paper_acc = calibrate_threshold([r["paper_score_n"] for r in rows], y)
    known = [r for r in rows if r["compliance_mm_n"] is not None]
    comp_thr, comp_acc = calibrate_threshold(
        [r["compliance_mm_n"] for r in known], [r["deformable"] for r in known], log=True
    )
    cal: dict[str, Any] = {
        "paper_threshold_n": paper_thr,
        "paper_calibration_accuracy": paper_acc,
        "accuracy_kind": "balanced (mean of the rigid and the deformable recall)",
        "compliance_threshold_mm_n": comp_thr,
        "stiffness_calibration_accuracy": comp_acc,
        "calibration_grasps": len(rows),
        "calibration_objects": [to_dict(o) for o in objects],
    }
    if cfg.hold_trials > 0:
        grid = [
            {
                **t,
                "split": "grip-calibration",
                "grip": "level",
                "load_n": load,
                "held_slip_mm": cfg.held_slip_mm,
                "seed": cfg.seed + 50_000,
            }
            for t in _probe_tasks(dataclasses.replace(cfg, grasps=1), objects, "", 0)
            for load in cfg.grip_loads_n
        ]
        print(f"[slipkit] rigidity: {len(grid)} grip-calibration holds ...", flush=True)
        grid_rows = run_logged(ex, rigidity_trial, grid, sink, "grip calibration")
        least: dict[str, float | None] = {}
        for o in objects:
            least[o.name] = _least_holding_load(
                [r for r in grid_rows if r["object_name"] == o.name]
            )
        top = max(cfg.grip_loads_n)
        rigid = [
            v if v is not None else top
            for o, v in zip(objects, least.values(), strict=True)
            if not o.deformable
        ]
        soft = [
            v if v is not None else top
            for o, v in zip(objects, least.values(), strict=True)
            if o.deformable
        ]
        fixed = cfg.grip_margin * max(rigid + soft)
        cal.update(
            least_holding_load_n=least,
            rigid_load_n=min(fixed, 150.0),
            fixed_load_n=min(fixed, 150.0),
            deformable_load_n=min(cfg.grip_margin * max(soft), 150.0) if soft else fixed,
        )
    return cal


def calibrate_rigidity(
    cfg: RigidityConfig,
    objects: list[HandObjectSpec] | None = None,
    out_root: str | Path = "runs",
    executor_config=None,
) -> Path:
    """``slipkit calibrate-rigidity``: writes ``calibration.json`` into a new run folder."""
    from slipkit.core.executor import make_executor

    objects = list(objects or load_hand_object_set(DEFAULT_CALIBRATION_OBJECTS))
    run = make_run_dir(out_root, "rigidity-calibration")
    write_json(
        run / "config.json", {"rigidity": to_dict(cfg), "objects": [to_dict(o) for o in objects]}
    )
    with (
        (run / "trials.jsonl").open("a", encoding="utf-8") as fh,
        make_executor(executor_config) as ex,
    ):
        cal = _calibrate(cfg, objects, ex, jsonl_sink(fh))
    write_json(run / "calibration.json", cal)
    _print_calibration(cal)
    print(f"run folder: {run}")
    return run


def _print_calibration(cal: dict) -> None:
    print(
        f"  paper threshold: load change > {cal['paper_threshold_n']:.1f} N "
        f"({cal['paper_calibration_accuracy']:.0%} on the calibration grasps); compliance "
        f"threshold {cal['compliance_threshold_mm_n']:.3f} mm/N "
        f"({cal['stiffness_calibration_accuracy']:.0%})"
    )
    if "fixed_load_n" in cal:
        print(
            f"  grip loads: fixed {cal['fixed_load_n']:.1f} N, class-aware deformable "
            f"{cal['deformable_load_n']:.1f} N"
        )


def run_rigidity(
    cfg: RigidityConfig,
    test_objects: list[HandObjectSpec] | None = None,
    calibration_objects: list[HandObjectSpec] | None = None,
    out_root: str | Path = "runs",
    executor_config=None,
    calibration: dict | None = None,
    quick: bool = False,
) -> Path:
    """The whole evaluation; returns the run folder."""
    from slipkit.core.executor import make_executor

    cal_objects = list(calibration_objects or load_hand_object_set(DEFAULT_CALIBRATION_OBJECTS))
    test_objects = list(test_objects or load_hand_object_set(DEFAULT_TEST_OBJECTS))
    run = make_run_dir(out_root, "rigidity" + ("-quick" if quick else ""))
    write_json(
        run / "config.json",
        {
            "rigidity": to_dict(cfg),
            "calibration_objects": [to_dict(o) for o in cal_objects],
            "test_objects": [to_dict(o) for o in test_objects],
            "calibration_given": calibration is not None,
        },
    )
    t0 = time.perf_counter()
    test_rows: list[dict] = []
    grip_rows: list[dict] = []
    sweep_rows: list[dict] = []
    cal = calibration
    fh = (run / "trials.jsonl").open("a", encoding="utf-8")
    sink = jsonl_sink(fh)
    try:
        with make_executor(executor_config) as ex:
            if cal is None:
                cal = _calibrate(cfg, cal_objects, ex, sink)
            write_json(run / "calibration.json", cal)
            _print_calibration(cal)
            tasks = _probe_tasks(cfg, test_objects, "test", cfg.seed + 10_000)
            print(f"[slipkit] rigidity: {len(tasks)} test grasps ...", flush=True)
            run_logged(ex, rigidity_trial, tasks, sink, "test", test_rows)
            sweep_objects = [
                o.with_(name=f"{o.shape}@{e:g}kPa", youngs_modulus_kpa=e)
                for o in _SWEEP_SHAPES
                for e in cfg.sweep_kpa
            ]
            if sweep_objects and cfg.sweep_grasps > 0:
                sweep_tasks = _probe_tasks(
                    dataclasses.replace(cfg, grasps=cfg.sweep_grasps),
                    sweep_objects,
                    "sweep",
                    cfg.seed + 30_000,
                )
                print(f"[slipkit] rigidity: {len(sweep_tasks)} sweep grasps ...", flush=True)
                run_logged(ex, rigidity_trial, sweep_tasks, sink, "sweep", sweep_rows)
            if cfg.hold_trials > 0 and "fixed_load_n" in cal:
                hold_cfg = dataclasses.replace(cfg, grasps=cfg.hold_trials)
                grip_tasks = [
                    {
                        **t,
                        "grip": grip,
                        "method": grip,
                        "load_n": cal["fixed_load_n"],
                        "rigid_load_n": cal["rigid_load_n"],
                        "deformable_load_n": cal["deformable_load_n"],
                        "stiffness_threshold": cal["compliance_threshold_mm_n"],
                        "held_slip_mm": cfg.held_slip_mm,
                    }
                    for t in _probe_tasks(hold_cfg, test_objects, "grip", cfg.seed + 20_000)
                    for grip in ("fixed", "class-aware")
                ]
                print(f"[slipkit] rigidity: {len(grip_tasks)} grip-study holds ...", flush=True)
                run_logged(ex, rigidity_trial, grip_tasks, sink, "grip study", grip_rows)
    finally:
        fh.close()
        if cal is not None and test_rows:
            try:
                from slipkit.hand.experiments.rigidity_report import write_report

                write_report(
                    run, cfg, cal, test_rows, grip_rows, time.perf_counter() - t0, sweep_rows
                )
            except Exception as err:  # a report must never lose the finished grasps
                print(f"  report could not be written: {err}")
    print(f"run folder: {run}")
    return run


# ---------------------------------------------------------------------- CLI
def _config_from_args(args) -> RigidityConfig:
    kw: dict[str, Any] = {"seed": args.seed}
    if getattr(args, "quick", False):
        kw.update(
            grasps=2,
            hold_trials=1,
            grip_loads_n=(6.0, 15.0, 25.0),
            sweep_kpa=(200.0, 2000.0),
            sweep_grasps=1,
        )
    if getattr(args, "trials", None) is not None:
        kw["grasps"] = args.trials
    return dataclasses.replace(RigidityConfig(), **kw)


def _executor(args):
    from slipkit.core.executor import ExecutorConfig

    return ExecutorConfig(
        kind=args.executor, workers=args.workers, ray_address=getattr(args, "ray_address", "")
    )


def run_cli(args) -> int:
    """``slipkit evaluate --task rigidity``."""
    cfg = _config_from_args(args)
    test = load_hand_object_set(args.objects) if getattr(args, "objects", None) else None
    cal_objects = (
        load_hand_object_set(args.calibration_objects)
        if getattr(args, "calibration_objects", None)
        else None
    )
    calibration = None
    if getattr(args, "calibration", None):
        p = Path(args.calibration)
        if not p.is_file():
            raise ConfigError(f"--calibration {str(p)!r} does not exist")
        calibration = json.loads(p.read_text(encoding="utf-8"))
        for key in ("paper_threshold_n", "compliance_threshold_mm_n"):
            if not isinstance(calibration.get(key), (int, float)):
                raise ConfigError(
                    f"--calibration {p.name!r}: field {key!r} is missing or not a number"
                )
    if getattr(args, "quick", False) and test is None:
        test = load_hand_object_set(DEFAULT_TEST_OBJECTS)[::2]
    run_rigidity(cfg, test, cal_objects, args.out, _executor(args), calibration, quick=args.quick)
    return 0


def calibrate_cli(args) -> int:
    """``slipkit calibrate-rigidity``."""
    cfg = _config_from_args(args)
    objects = load_hand_object_set(args.objects) if args.objects else None
    calibrate_rigidity(cfg, objects, args.out, _executor(args))
    return 0
