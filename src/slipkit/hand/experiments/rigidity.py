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
``calibration.json`` as soon as the calibration is done, ``summary.json``, ``report.md`` and
the plots at the end (after Ctrl-C from what finished). ``slipkit evaluate --resume RUN_DIR``
continues an interrupted run: a finished calibration is read back from ``calibration.json``
(an unfinished one runs again), the finished test, sweep and grip-study grasps from
``trials.jsonl`` (a torn last line is dropped); only the rest runs. One grasp: :mod:`.rigidity_trial`; summary and report:
:mod:`.rigidity_report`; the task registration: :mod:`.tasks`.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

from slipkit.core.config import ConfigError, param, validate
from slipkit.core.executor import ExecutorConfig, make_executor
from slipkit.core.runs import jsonl_sink, read_run_config, write_json, write_text
from slipkit.hand.control.rigidity import RigidityProbeConfig, calibrate_threshold
from slipkit.hand.distribution import HandDistribution, check_seed, sample
from slipkit.hand.experiments.episode import run_records
from slipkit.hand.experiments.records import finite_sink, json_ready
from slipkit.hand.experiments.rigidity_calibration import GripLoads, RigidityCalibration
from slipkit.hand.experiments.rigidity_report import RigidityRunData, write_report
from slipkit.hand.experiments.rigidity_trial import CLASS_AWARE, GraspSpec, rigidity_trial
from slipkit.hand.objects import HandObjectSpec, bundled_object_set

__all__ = ["RigidityConfig", "calibrate_rigidity", "run_rigidity", "report_from_run"]

#: the grip study's grips: every object at the fixed load, or at its class's load
_FIXED = "fixed"
_GRIP_STUDY = (_FIXED, CLASS_AWARE)
#: no grip load above this, N
_MAX_LOAD_N = 150.0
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

    grasps: int = param(
        3, ge=1, le=1000, doc="Classification grasps per object (the bundled sets' runs: 8)."
    )
    hold_trials: int = param(1, ge=0, le=100, doc="Grip-study trials per test object and grip.")
    grip_loads_n: tuple[float, ...] = param(
        (6.0, 10.0, 15.0, 20.0, 25.0, 30.0),
        unit="N",
        gt=0.0,
        le=150.0,
        doc="Motor loads tried when calibrating the grip study's loads (below the load at "
        "which the distal links curl: a curled, uneven grip shoves the object sideways "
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
        (50.0, 200.0, 500.0, 700.0, 1000.0, 1400.0, 2000.0, 5000.0),
        unit="kPa",
        gt=0.0,
        le=5000.0,
        doc="Detection-limit sweep: Young's moduli of a deformable cylinder, sphere and box.",
    )
    sweep_grasps: int = param(
        9,
        ge=0,
        le=100,
        doc="Grasps per shape and modulus in the sweep (each with its own seed: depth, "
        "sensor gains; the same seeds at every modulus). Near the limit the share called "
        "deformable rests on a few grasps whose geometry reads them high or low at every "
        "modulus, so 3 grasps move a limit by a grid step (docs/rigidity_evaluation/"
        "general/NOTES.md).",
    )
    seed: int = param(0, ge=0, le=2**31 - 1, doc="Base seed.")
    probe: RigidityProbeConfig = param(RigidityProbeConfig())
    calibration_objects: tuple[HandObjectSpec, ...] = param(
        (),
        doc="The labelled calibration objects (an object file); none: calibration_draws "
        "training draws (protocol general) or the bundled rigidity_calibration set.",
    )
    test_objects: tuple[HandObjectSpec, ...] = param(
        (),
        doc="The held-out test objects (an object file); none: test_draws evaluation draws "
        "(protocol general) or the bundled rigidity_test set.",
    )
    calibration: str = param(
        "",
        doc="calibration.json of calibrate-rigidity; empty: calibrate in this run.",
    )
    protocol: str = param(
        "general",
        choices=("general", "objects"),
        doc="general: calibrate on training draws of the distribution, test on evaluation "
        "draws; objects: the bundled calibration and test sets.",
    )
    distribution: HandDistribution = param(
        HandDistribution(deformable_fraction=0.8, youngs_modulus_kpa=(20.0, 1000.0)),
        doc="The objects' distribution (protocol general): most round and box shapes soft, "
        "up to 1000 kPa (about 17, 10 and 31 N/mm squeezed: the stiffest of each shape lie "
        "near or past the hand's detection limit).",
    )
    calibration_draws: int = param(40, ge=2, le=10000, doc="Training draws to calibrate on.")
    test_draws: int = param(60, ge=1, le=10000, doc="Evaluation draws to test on.")
    train_seed: int = param(
        0, ge=0, le=2**31 - 1, doc="Seed of the calibration draws (a training seed)."
    )
    eval_seed: int = param(
        1_000_000, ge=0, le=2**31 - 1, doc="Seed of the test draws (an evaluation seed)."
    )

    def __post_init__(self) -> None:
        validate(self)
        check_seed(self.train_seed, "train", "train_seed")
        check_seed(self.eval_seed, "eval", "eval_seed")

    def calibration_set(self) -> tuple[HandObjectSpec, ...]:
        """The labelled objects the thresholds and grip loads are calibrated on."""
        if self.calibration_objects:
            return self.calibration_objects
        if self.protocol == "objects":
            return bundled_object_set("rigidity_calibration")
        return sample(self.calibration_draws, self.train_seed, self.distribution)

    def test_set(self) -> tuple[HandObjectSpec, ...]:
        """The held-out objects the classifiers are tested on."""
        if self.test_objects:
            return self.test_objects
        if self.protocol == "objects":
            return bundled_object_set("rigidity_test")
        return sample(self.test_draws, self.eval_seed, self.distribution)

    def check(self) -> None:
        """Before the run (and before its folder is made): a given calibration file is valid."""
        if self.calibration:
            RigidityCalibration.load(self.calibration)

    def quick(self) -> RigidityConfig:
        """Two grasps per object, every other test object, a coarse grip grid and sweep."""
        return dataclasses.replace(
            self,
            grasps=2,
            hold_trials=1,
            grip_loads_n=(6.0, 15.0, 25.0),
            sweep_kpa=(200.0, 2000.0),
            sweep_grasps=1,
            test_objects=(
                self.test_set()[::2] if self.test_objects or self.protocol == "objects" else ()
            ),
            calibration_draws=8,
            test_draws=6,
        )


# ---------------------------------------------------------------------- stages
def _probe_specs(
    cfg: RigidityConfig, objects, split: str, seed0: int, grasps: int | None = None
) -> list[GraspSpec]:
    n = cfg.grasps if grasps is None else grasps
    return [
        GraspSpec(
            split,
            o,
            o.name,
            seed0 + i,
            roll=cfg.roll_deg,
            mass_spread=cfg.mass_spread,
            depth_jitter_mm=cfg.depth_jitter_mm,
            probe=cfg.probe,
        )
        for o in objects
        for i in range(n)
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


def _thresholds(rows: list[dict], objects) -> RigidityCalibration:
    """Both classifiers' thresholds from the labelled calibration grasps."""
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
    return RigidityCalibration(
        paper_threshold_n=paper_thr,
        paper_calibration_accuracy=paper_acc,
        compliance_threshold_mm_n=comp_thr,
        stiffness_calibration_accuracy=comp_acc,
        calibration_grasps=len(rows),
        calibration_objects=tuple(objects),
    )


def _grip_loads(cfg: RigidityConfig, ex, log) -> GripLoads:
    """The least holding load of every calibration object; the fixed and the deformable
    grip loads from them (times the margin)."""
    objects = cfg.calibration_set()
    grid = [
        dataclasses.replace(
            t,
            split="grip-calibration",
            grip="level",
            load_n=load,
            held_slip_mm=cfg.held_slip_mm,
            seed=cfg.seed + 50_000,
        )
        for t in _probe_specs(cfg, objects, "", 0, grasps=1)
        for load in cfg.grip_loads_n
    ]
    print(f"[slipkit] rigidity: {len(grid)} grip-calibration holds ...", flush=True)
    grid_rows = run_records(ex, rigidity_trial, grid, log, "grip calibration", [])
    least = {
        o.name: _least_holding_load([r for r in grid_rows if r["object_name"] == o.name])
        for o in objects
    }
    top = max(cfg.grip_loads_n)
    loads = [(o, v if v is not None else top) for o, v in zip(objects, least.values(), strict=True)]
    rigid = [v for o, v in loads if not o.deformable]
    soft = [v for o, v in loads if o.deformable]
    fixed = cfg.grip_margin * max(rigid + soft)
    return GripLoads(
        least_holding_load_n=least,
        rigid_load_n=min(fixed, _MAX_LOAD_N),
        fixed_load_n=min(fixed, _MAX_LOAD_N),
        deformable_load_n=min(cfg.grip_margin * max(soft), _MAX_LOAD_N) if soft else fixed,
    )


def _calibrate(cfg: RigidityConfig, ex, log) -> RigidityCalibration:
    """Stage 1: thresholds from labelled grasps, grip loads from a load grid."""
    objects = cfg.calibration_set()
    specs = _probe_specs(cfg, objects, "calibration", cfg.seed)
    print(f"[slipkit] rigidity: {len(specs)} calibration grasps ...", flush=True)
    rows = run_records(ex, rigidity_trial, specs, log, "calibration", [])
    cal = _thresholds([r for r in rows if not r.get("probe_failed")], objects)
    if cfg.hold_trials > 0:
        cal = dataclasses.replace(cal, grip_loads=_grip_loads(cfg, ex, log))
    return cal


def _print_calibration(cal: RigidityCalibration) -> None:
    print(
        f"  paper threshold: load change > {cal.paper_threshold_n:.1f} N "
        f"({cal.paper_calibration_accuracy:.0%} on the calibration grasps); compliance "
        f"threshold {cal.compliance_threshold_mm_n:.3f} mm/N "
        f"({cal.stiffness_calibration_accuracy:.0%})"
    )
    if cal.grip_loads is not None:
        print(
            f"  grip loads: fixed {cal.grip_loads.fixed_load_n:.1f} N, class-aware deformable "
            f"{cal.grip_loads.deformable_load_n:.1f} N"
        )


def calibrate_rigidity(
    cfg: RigidityConfig, run_dir: Path, executor_config: ExecutorConfig | None = None
) -> Path:
    """``slipkit calibrate-rigidity``: writes ``calibration.json`` into ``run_dir``."""
    run_dir = Path(run_dir)
    with (
        (run_dir / "trials.jsonl").open("a", encoding="utf-8") as fh,
        make_executor(executor_config) as ex,
    ):
        cal = _calibrate(cfg, ex, finite_sink(jsonl_sink(fh)))
    write_json(run_dir / "calibration.json", json_ready(cal.to_dict()))
    _print_calibration(cal)
    print(f"run folder: {run_dir}")
    return run_dir


def _sweep_specs(cfg: RigidityConfig) -> list[GraspSpec]:
    objects = [
        o.with_(name=f"{o.shape}@{e:g}kPa", youngs_modulus_kpa=e)
        for o in _SWEEP_SHAPES
        for e in cfg.sweep_kpa
    ]
    return _probe_specs(cfg, objects, "sweep", cfg.seed + 30_000, grasps=cfg.sweep_grasps)


def _grip_specs(cfg: RigidityConfig, cal: RigidityCalibration, loads: GripLoads) -> list[GraspSpec]:
    return [
        dataclasses.replace(
            t,
            grip=grip,
            method=grip,
            load_n=loads.fixed_load_n,
            rigid_load_n=loads.rigid_load_n,
            deformable_load_n=loads.deformable_load_n,
            stiffness_threshold=cal.compliance_threshold_mm_n,
            held_slip_mm=cfg.held_slip_mm,
        )
        for t in _probe_specs(
            cfg, cfg.test_set(), "grip", cfg.seed + 20_000, grasps=cfg.hold_trials
        )
        for grip in _GRIP_STUDY
    ]


_STAGES = ("test", "sweep", "grip")


def _row_key(split, object_name, seed, method) -> str:
    return json.dumps([split, object_name, seed, method])


def _spec_key(spec: GraspSpec) -> str:
    return _row_key(spec.split, spec.object_name, spec.seed, spec.method)


def _resumed_rows(run_dir: Path, calibrated: bool) -> dict[str, dict]:
    """The finished stage rows of an interrupted run's ``trials.jsonl`` by grasp; the log is
    rewritten atomically with the complete lines only (without the calibration's rows when
    the calibration did not finish: it runs again)."""
    path = run_dir / "trials.jsonl"
    if not path.is_file():
        return {}
    kept, done = [], {}
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue  # a line torn by a kill
        if not isinstance(row, dict):
            continue
        if row.get("split") in _STAGES:
            done[_row_key(row["split"], row.get("object_name"), row.get("seed"),
                          row.get("method"))] = row  # fmt: skip
        elif not calibrated:
            continue
        kept.append(line + "\n")
    write_text(path, "".join(kept))
    return done


def _run_stage(ex, specs, log, label: str, into: list[dict], done: dict[str, dict]) -> None:
    """The stage's grasps that are not in ``done`` (a resumed run's finished rows)."""
    keys = [_spec_key(s) for s in specs]
    if len(set(keys)) != len(keys):  # grasps not told apart by their rows: run them all
        done = {}
    into.extend(done[k] for k in keys if k in done)
    todo = [s for s, k in zip(specs, keys, strict=True) if k not in done]
    if len(todo) < len(specs):
        print(f"[slipkit] rigidity: {label}: {len(specs) - len(todo)} grasps already done")
    run_records(ex, rigidity_trial, todo, log, label, into)
    into[:] = json_ready(into)  # as the log holds them (null, not NaN): resumed or not


def _stages(cfg: RigidityConfig, run_dir: Path, ex, log, data: RigidityRunData, done: dict) -> None:
    if data.cal is None:
        data.cal = _calibrate(cfg, ex, log)
    write_json(run_dir / "calibration.json", json_ready(data.cal.to_dict()))
    _print_calibration(data.cal)
    specs = _probe_specs(cfg, cfg.test_set(), "test", cfg.seed + 10_000)
    print(f"[slipkit] rigidity: {len(specs)} test grasps ...", flush=True)
    _run_stage(ex, specs, log, "test", data.test, done)
    sweep = _sweep_specs(cfg)
    if sweep:
        print(f"[slipkit] rigidity: {len(sweep)} sweep grasps ...", flush=True)
        _run_stage(ex, sweep, log, "sweep", data.sweep, done)
    if cfg.hold_trials > 0 and data.cal.grip_loads is not None:
        specs = _grip_specs(cfg, data.cal, data.cal.grip_loads)
        print(f"[slipkit] rigidity: {len(specs)} grip-study holds ...", flush=True)
        _run_stage(ex, specs, log, "grip study", data.grip, done)


def _run_data(cfg: RigidityConfig) -> RigidityRunData:
    return RigidityRunData(cfg.grasps, cfg.mass_spread, cfg.depth_jitter_mm, cfg.probe)


def run_rigidity(
    cfg: RigidityConfig, run_dir: Path, executor_config: ExecutorConfig | None = None
) -> Path:
    """The whole evaluation into the run folder ``run_dir`` (made by the caller; a folder
    of an interrupted run resumes, see the module docstring)."""
    run_dir = Path(run_dir)
    data = _run_data(cfg)
    data.cal = RigidityCalibration.load(cfg.calibration) if cfg.calibration else None
    calibrated = (run_dir / "calibration.json").is_file()
    if data.cal is None and calibrated:  # resumed after the calibration had finished
        data.cal = RigidityCalibration.load(run_dir / "calibration.json")
    done = _resumed_rows(run_dir, calibrated or data.cal is not None)
    t0 = time.perf_counter()
    with (run_dir / "trials.jsonl").open("a", encoding="utf-8") as fh:
        try:
            with make_executor(executor_config) as ex:
                _stages(cfg, run_dir, ex, finite_sink(jsonl_sink(fh)), data, done)
        finally:
            if data.cal is not None and data.test:
                data.wall_s = time.perf_counter() - t0
                try:
                    write_report(run_dir, data)
                except Exception as err:  # a report must never lose the finished grasps
                    print(f"  report could not be written: {err}")
    print(f"run folder: {run_dir}")
    return run_dir


def report_from_run(run: str | Path) -> Path:
    """Render ``report.md``, ``summary.json`` and the plots again from a run folder's
    ``config.json``, ``calibration.json`` and ``trials.jsonl`` (e.g. after Ctrl-C)."""
    run = Path(run)
    for name in ("config.json", "calibration.json", "trials.jsonl"):
        if not (run / name).is_file():
            raise ConfigError(f"run folder {str(run)!r} has no {name}")
    cfg = read_run_config(run, RigidityConfig)
    data = _run_data(cfg)
    data.cal = RigidityCalibration.load(run / "calibration.json")
    rows = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines() if line]
    data.test, data.grip, data.sweep = (
        [r for r in rows if r.get("split") == k] for k in ("test", "grip", "sweep")
    )
    if (run / "summary.json").is_file():
        data.wall_s = json.loads((run / "summary.json").read_text()).get("wall_time_s", 0.0)
    return write_report(run, data)
