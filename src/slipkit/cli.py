"""The ``slipkit`` command. Thin: parse, call one function, print and plot."""

from __future__ import annotations

import argparse
import sys
import time

from slipkit.core.config import ConfigError

__all__ = ["main"]


def _world_config(args):
    from slipkit.core.config import from_dict, load_mapping
    from slipkit.pivot.objects import load_object
    from slipkit.pivot.world import PivotWorldConfig

    cfg = PivotWorldConfig()
    if getattr(args, "config", None):
        cfg = from_dict(PivotWorldConfig, load_mapping(args.config))
    if getattr(args, "object", None):
        import dataclasses

        cfg = dataclasses.replace(cfg, object=load_object(args.object))
    return cfg


def _cmd_slip(args, name: str = "slip") -> int:
    from slipkit.core.config import to_dict
    from slipkit.core.runs import make_run_dir, write_json
    from slipkit.pivot.experiments.scripted_slip import ScriptedSlipConfig, run_scripted_slip
    from slipkit.pivot.plots import plot_slip_trace
    from slipkit.pivot.world import PivotWorld

    world_cfg = _world_config(args)
    slip_cfg = ScriptedSlipConfig(
        target_deg=args.target_deg, open_force_n=args.open_force_n, seed=args.seed
    )
    run = make_run_dir(args.out, name)
    write_json(run / "config.json", {"world": to_dict(world_cfg), "protocol": to_dict(slip_cfg)})
    t0 = time.perf_counter()
    print(
        f"[slipkit] scripted slip: hold, open to {slip_cfg.open_force_n:g} N, "
        f"re-close at {slip_cfg.target_deg:g} deg (from touch) ...",
        flush=True,
    )
    trace = run_scripted_slip(PivotWorld(world_cfg), slip_cfg)
    summary = trace.summary()
    summary["wall_time_s"] = time.perf_counter() - t0
    write_json(run / "summary.json", summary)
    png = plot_slip_trace(
        trace, run / "slip_trace.png", title=f"scripted slip to {slip_cfg.target_deg:g} deg"
    )
    print(
        f"  opened at {summary['open_time_s']:.2f} s, re-close commanded at "
        f"{summary['close_command_time_s']:.2f} s at {summary['angle_at_close_command_deg']:.1f} deg"
    )
    print(
        f"  final angle {summary['final_angle_deg']:.1f} deg (turned "
        f"{summary['turn_after_close_command_deg']:.1f} deg after the command, at rest after "
        f"{summary['time_to_rest_after_close_s'] * 1e3:.0f} ms); linear slip "
        f"{summary['max_linear_slip_mm']:.1f} mm; dropped: {summary['dropped']}"
    )
    print(
        f"  touch estimate at the end is off by {summary['tactile_angle_error_final_deg']:+.1f} deg"
    )
    print(f"  plot: {png}")
    print(f"run folder: {run}")
    return 0


def _cmd_demo(args) -> int:
    from slipkit.pivot.experiments.main_job import MainJobConfig, run_main_job

    job = MainJobConfig.quick() if args.quick else MainJobConfig()
    job = MainJobConfig(**{**job.__dict__, "seed": args.seed})
    run = run_main_job(args.out, job, executor_config(args))
    print(f"run folder: {run}")
    return 0


def _cmd_check_objects(args) -> int:
    from slipkit.pivot.objects import load_object_set

    specs = load_object_set(args.file)
    for s in specs:
        print(
            f"{s.name}: {s.shape} {s.length_mm:g}x{s.width_mm:g}x{s.thickness_mm:g} mm, "
            f"{s.mass_kg:g} kg, grasp offset {s.grasp_offset_mm:g} mm, friction {s.friction:g}"
        )
    print(f"{len(specs)} object(s) OK")
    return 0


def _cmd_config(args) -> int:
    from slipkit.core.config import describe
    from slipkit.pivot.world import PivotWorldConfig

    for name, default, allowed, doc in describe(PivotWorldConfig):
        print(f"{name:42s} {default:>12s}  {allowed:28s} {doc}")
    return 0


DEFAULT_DATASET = "data/pivot-demos"


def _cmd_collect(args) -> int:
    from slipkit.pivot.experiments.demonstrations import DemoConfig, collect

    demo_cfg = DemoConfig(episodes=args.episodes, seed=args.seed)
    collect(_world_config(args), demo_cfg, args.out, executor_config(args))
    print(f"dataset: {args.out}")
    return 0


def _model_and_train_configs(args):
    from slipkit.pivot.experiments.predictive import load_model_config
    from slipkit.pivot.model.dpm import ModelConfig, TrainConfig

    if args.model_config:
        model_cfg = load_model_config(args.model_config)
    else:
        model_cfg = ModelConfig(hidden=tuple(args.hidden), activation=args.activation)
    return model_cfg, TrainConfig(max_epochs=args.max_epochs, seed=args.seed)


def _cmd_train(args) -> int:
    from slipkit.core.runs import make_run_dir
    from slipkit.pivot.data.dataset import DatasetConfig
    from slipkit.pivot.experiments.predictive import train_pipeline

    dataset_cfg = DatasetConfig(
        label=args.label,
        split=args.split,
        seed=args.seed,
        label_median_frames=args.label_median_frames,
    )
    model_cfg, train_cfg = _model_and_train_configs(args)
    run = make_run_dir(args.out, "train")
    train_pipeline(
        args.data, run, dataset_cfg, model_cfg, train_cfg, compare_splits=not args.no_compare_splits
    )
    print(f"run folder: {run}")
    return 0


def _cmd_search(args) -> int:
    from slipkit.core.runs import make_run_dir
    from slipkit.pivot.data.dataset import DatasetConfig
    from slipkit.pivot.experiments.predictive import SearchConfig, search_pipeline

    search_cfg = SearchConfig(
        depths=tuple(args.depths),
        widths=tuple(args.widths),
        activations=tuple(args.activations),
        max_epochs=args.max_epochs,
    )
    run = make_run_dir(args.out, "search")
    search_pipeline(
        args.data,
        run,
        search_cfg,
        DatasetConfig(label=args.label, seed=args.seed),
        executor_cfg=executor_config(args),
    )
    print(f"run folder: {run}")
    return 0


def _cmd_calibrate_rigidity(args) -> int:
    from slipkit.hand.experiments.rigidity import calibrate_cli

    return calibrate_cli(args)


def _cmd_evaluate(args) -> int:
    from slipkit.registry import run_task

    return run_task(args.task, args)


def add_executor_args(sp: argparse.ArgumentParser) -> None:
    """--executor / --workers / --ray-address, shared by every parallel command."""
    sp.add_argument("--executor", default="local", help="local (process pool), serial or ray")
    sp.add_argument("--workers", type=int, default=0, help="worker processes (0 = CPU cores)")
    sp.add_argument("--ray-address", default="", help="Ray cluster address (with --executor ray)")


def executor_config(args):
    from slipkit.core.executor import ExecutorConfig

    return ExecutorConfig(kind=args.executor, workers=args.workers, ray_address=args.ray_address)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="slipkit", description="Controlling slip with touch.")
    sub = p.add_subparsers(dest="command", required=True)

    def slip_args(sp):
        sp.add_argument("--target-deg", type=float, default=120.0, help="re-close angle (deg)")
        sp.add_argument(
            "--open-force-n", type=float, default=1.5, help="grip force while slipping (N)"
        )
        sp.add_argument("--seed", type=int, default=0)
        sp.add_argument("--object", help="object file (YAML/JSON, see slipkit.pivot.objects)")
        sp.add_argument("--config", help="world config file (YAML/JSON of PivotWorldConfig)")
        sp.add_argument("--out", default="runs", help="folder for run folders")

    d = sub.add_parser("demo", help="the main job: collect, train, evaluate, transport, report")
    d.add_argument("--quick", action="store_true", help="a one-minute version")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--out", default="runs", help="folder for run folders")
    add_executor_args(d)
    d.set_defaults(func=_cmd_demo)
    s = sub.add_parser("slip", help="hold, open slightly, re-close at a chosen angle")
    slip_args(s)
    s.set_defaults(func=_cmd_slip)
    c = sub.add_parser("check-objects", help="validate an object (set) file")
    c.add_argument("file")
    c.set_defaults(func=_cmd_check_objects)
    co = sub.add_parser(
        "collect", help="record demonstrations into a LeRobot v3 dataset (resumable)"
    )
    co.add_argument("--out", default=DEFAULT_DATASET, help="dataset folder")
    co.add_argument("--episodes", type=int, default=100, help="demonstrations (the paper: 100)")
    co.add_argument("--seed", type=int, default=0)
    co.add_argument("--object", help="base object file (YAML/JSON)")
    co.add_argument("--config", help="world config file (YAML/JSON)")
    add_executor_args(co)
    co.set_defaults(func=_cmd_collect)

    def model_args(sp):
        sp.add_argument("--data", default=DEFAULT_DATASET, help="dataset folder (slipkit collect)")
        sp.add_argument("--out", default="runs", help="folder for run folders")
        sp.add_argument("--label", default="accel_angle", help="accel_angle (paper) or true_angle")
        sp.add_argument("--seed", type=int, default=0)

    tr = sub.add_parser("train", help="train the deep predictive model, export it, evaluate it")
    model_args(tr)
    tr.add_argument(
        "--split", default="episodes", help="episodes (held-out demos) or samples (paper)"
    )
    tr.add_argument(
        "--label-median-frames",
        type=int,
        default=0,
        help="centred running median over N frames of the labels (0 = raw, as the paper)",
    )
    tr.add_argument("--hidden", type=int, nargs="+", default=[128] * 5, help="hidden layer widths")
    tr.add_argument("--activation", default="relu")
    tr.add_argument("--model-config", help="a best_model_config.json from slipkit search")
    tr.add_argument("--max-epochs", type=int, default=300)
    tr.add_argument(
        "--no-compare-splits", action="store_true", help="skip the leaky-split comparison"
    )
    tr.set_defaults(func=_cmd_train)
    se = sub.add_parser("search", help="grid search over the network structure")
    model_args(se)
    se.add_argument("--depths", type=int, nargs="+", default=[3, 5, 7])
    se.add_argument("--widths", type=int, nargs="+", default=[64, 128, 256])
    se.add_argument("--activations", nargs="+", default=["relu", "tanh", "elu"])
    se.add_argument("--max-epochs", type=int, default=150)
    add_executor_args(se)
    se.set_defaults(func=_cmd_search)
    e = sub.add_parser("evaluate", help="run an evaluation task (see slipkit.registry)")
    e.add_argument("--task", required=True, help="which evaluation to run")
    e.add_argument("--trials", type=int, default=None, help="trials per condition (task default)")
    e.add_argument("--objects", default=None, help="object set file (YAML/JSON)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", default="runs", help="folder for run folders")
    e.add_argument("--quick", action="store_true", help="a small, fast version of the task")
    e.add_argument("--model", help="model.onnx (pivot, transport)")
    e.add_argument(
        "--calibration", default=None, help="calibration.json of calibrate-rigidity (rigidity)"
    )
    e.add_argument(
        "--calibration-objects",
        default=None,
        help="labelled calibration object set (rigidity; default: the bundled set)",
    )
    e.add_argument(
        "--data", default=DEFAULT_DATASET, help="demonstrations dataset (pivot: open-loop baseline)"
    )
    add_executor_args(e)
    e.set_defaults(func=_cmd_evaluate)
    rc = sub.add_parser(
        "calibrate-rigidity",
        help="choose the rigidity classifiers' thresholds and grip loads from labelled grasps",
    )
    rc.add_argument(
        "--objects", default=None, help="labelled object set (YAML/JSON; default: bundled)"
    )
    rc.add_argument("--trials", type=int, default=None, help="grasps per object")
    rc.add_argument("--seed", type=int, default=0)
    rc.add_argument("--out", default="runs", help="folder for run folders")
    rc.add_argument("--quick", action="store_true", help="a small, fast calibration")
    add_executor_args(rc)
    rc.set_defaults(func=_cmd_calibrate_rigidity)
    k = sub.add_parser("config", help="list every world config field, default and range")
    k.set_defaults(func=_cmd_config)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ConfigError as err:
        print(f"slipkit: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("slipkit: interrupted; finished results are kept in the run folder", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
