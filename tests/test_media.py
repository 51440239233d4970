"""Trial videos, Rerun recordings and `slipkit view`: replays equal the recorded trials."""

import json
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np

from slipkit.core.runs import write_json
from slipkit.pivot.control.catalog import ControllerSpec
from slipkit.pivot.experiments.episode import EndRules, run_episode, trial_world
from slipkit.pivot.experiments.evaluation import (
    PivotEvalConfig,
    UnseenConfig,
    draw_specs,
    unseen_tasks,
)
from slipkit.pivot.experiments.media import trial_video, write_trial_media
from slipkit.pivot.experiments.summary import TrialRecord
from slipkit.pivot.experiments.tasks import PivotTaskConfig, view_pivot_trial
from slipkit.pivot.objects import ObjectSet, bundled_object_set
from slipkit.pivot.world import PivotWorldConfig

REACTIVE = ControllerSpec("reactive")
RULES = EndRules(rest_s=0.3)
OBJECTS = bundled_object_set("pivot_in_range")[:1]


def _spec(target=70.0):
    cfg = PivotEvalConfig(targets_deg=(target,), trials_per_target=1)
    return draw_specs(cfg, OBJECTS, "in_range", 1, cfg.targets_deg, salt=10)[0]


def test_video_shows_the_trial_and_the_taxels(tmp_path):
    world_cfg, spec = PivotWorldConfig(), _spec()
    recorded = run_episode(trial_world(world_cfg, spec), REACTIVE.build(), spec, RULES)
    path, replay = trial_video(tmp_path / "t.mp4", world_cfg, spec, REACTIVE, None, RULES)
    assert replay.result.final_deg == recorded.final_deg  # the replay is the trial
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(*meta["size"][::-1], 3) for f in reader]
    assert meta["fps"] == 12.5 and len(frames) == -(-len(replay.frames) // 8)
    first, last = frames[0], frames[-1]
    scene, pads = slice(0, 320), slice(330, first.shape[1])
    # the bar turned: the scene changed; the pads show pressure (colour-mapped, not black)
    assert np.abs(first[:, scene].astype(int) - last[:, scene]).mean() > 1.0
    assert first[:, pads].mean() > 20
    assert path.stat().st_size > 10_000


def test_rerun_file_holds_scene_taxels_angles_predictions_and_commands(tmp_path):
    from rerun.chunk import RrdReader

    world_cfg = PivotWorldConfig()
    rrd = tmp_path / "trials.rrd"
    paths = write_trial_media(world_cfg, [(_spec(), (REACTIVE,))], None, RULES, tmp_path, str(rrd))
    assert [p.name for p in paths] == ["reactive-0.mp4"]
    rows: dict[str, int] = {}
    for chunk in RrdReader(rrd).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    n = rows["/trial0/reactive/angle/true"]
    assert (
        n > 100
        and rows["/trial0/reactive/taxels/left"] == n == rows["/trial0/reactive/taxels/right"]
    )
    assert rows["/trial0/reactive/angle/estimate"] == n
    assert rows["/trial0/reactive/scene"] == -(-n // 8)
    assert 1 <= rows["/trial0/reactive/command/closing"] < n  # the opening(s) and the re-close


def test_view_replays_a_trial_of_the_run_and_needs_a_display(tmp_path):
    cfg = PivotTaskConfig(
        evaluation=PivotEvalConfig(targets_deg=(100.0,), trials_per_target=1),
        object_sets=(ObjectSet("in_range", OBJECTS),),
    )
    run = tmp_path / "run"
    run.mkdir()
    import slipkit.registry  # noqa: F401
    from slipkit.core.registry import config_document, get_task

    write_json(run / "config.json", config_document(get_task("evaluate", "pivot"), cfg))
    write_json(run / "controllers.json", {"methods": [REACTIVE.record()]})
    spec = _spec(100.0)
    rules = EndRules(rest_s=cfg.evaluation.rest_s)
    result = run_episode(trial_world(cfg.world, spec), REACTIVE.build(), spec, rules)
    (run / "trials.jsonl").write_text(
        json.dumps(TrialRecord("reactive", spec, result).row()) + "\n"
    )
    replay = view_pivot_trial(run, 0, show=False)
    assert replay.result.final_deg == result.final_deg and replay.result.dropped == result.dropped
    env = {"PATH": "/usr/bin:/bin", "MUJOCO_GL": "egl"}  # no DISPLAY
    code = "import sys; from slipkit.cli import main; sys.exit(main(sys.argv[1:]))"
    cli = subprocess.run([sys.executable, "-c", code, "view", str(run), "--trial", "0"],
                         env=env, capture_output=True, text=True)  # fmt: skip
    assert cli.returncode == 2 and "needs a display" in cli.stderr and "Traceback" not in cli.stderr
    bad = subprocess.run([sys.executable, "-c", code, "view", str(run), "--trial", "5"],
                         env=env, capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and "the run has trials 0..0" in bad.stderr
    assert Path(run / "trials.jsonl").is_file()


def test_view_replays_an_unseen_benchmark_trial_in_its_condition(tmp_path):
    # a row of the unseen benchmark at twice the noise and latency: its draw and its world
    # (noise x2) are regenerated from the run's config
    cfg = PivotTaskConfig(
        evaluation=PivotEvalConfig(targets_deg=(100.0,), trials_per_target=1),
        object_sets=(ObjectSet("in_range", OBJECTS),),
        unseen=UnseenConfig(objects=2),
    )
    run = tmp_path / "run"
    run.mkdir()
    import slipkit.registry  # noqa: F401
    from slipkit.core.registry import config_document, get_task

    write_json(run / "config.json", config_document(get_task("evaluate", "pivot"), cfg))
    write_json(run / "controllers.json", {"methods": [REACTIVE.record()]})
    rules = EndRules(rest_s=cfg.evaluation.rest_s)
    tasks, names = unseen_tasks(cfg.world, cfg.evaluation, cfg.unseen, (REACTIVE,), "", rules)
    assert names == ["unseen", "unseen_x2"]
    world, spec = tasks[-1][0], tasks[-1][1]
    assert spec.object_set == "unseen_x2" and spec.object.name.startswith("s80000_")
    assert world.tactile.noise_kpa == 2 * cfg.world.tactile.noise_kpa
    result = run_episode(trial_world(world, spec), REACTIVE.build(), spec, rules)
    (run / "trials.jsonl").write_text(
        json.dumps(TrialRecord("reactive", spec, result).row()) + "\n"
    )
    replay = view_pivot_trial(run, 0, show=False)
    assert replay.result.final_deg == result.final_deg


def test_hand_video_shows_the_hold_and_the_barometers(tmp_path):
    from slipkit.hand.experiments.hold_media import hold_video
    from slipkit.hand.experiments.hold_trial import RecordingSpec, run_trial
    from slipkit.hand.objects import DEFAULT_HAND_OBJECTS

    spec = RecordingSpec(DEFAULT_HAND_OBJECTS[1], "obj", 90.0, "gravity", seed=3, level=0.7)
    path, result = hold_video(tmp_path / "hold.mp4", spec)
    plain = run_trial(spec)  # watching changes nothing
    assert result.metrics == plain.metrics and result.final_targets_rad == plain.final_targets_rad
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(*meta["size"][::-1], 3) for f in reader]
    assert meta["fps"] == 10.0 and len(frames) > 40  # touch, squeeze, lift, carry at 10 fps
    scene, pads = slice(0, 320), slice(330, frames[0].shape[1])
    assert frames[0][:, pads].mean() < frames[-1][:, pads].mean()  # touch, then the grip
    assert np.abs(frames[0][:, scene].astype(int) - frames[-1][:, scene]).mean() > 1.0  # moved


def test_hand_rerun_file_holds_pressures_motors_commands_truth_and_scene(tmp_path):
    from rerun.chunk import RrdReader

    from slipkit.hand.experiments.hold_rerun import log_hold_rerun
    from slipkit.hand.experiments.hold_trial import ClosedLoopSpec
    from slipkit.hand.objects import DEFAULT_HAND_OBJECTS

    spec = ClosedLoopSpec(DEFAULT_HAND_OBJECTS[1], "obj", 90.0, "gravity", 3,
                          detector="threshold", grip="paper", method="threshold+paper")  # fmt: skip
    rrd = log_hold_rerun(tmp_path / "hold.rrd", [spec, spec])  # one trial per method
    rows: dict[str, int] = {}
    for chunk in RrdReader(rrd).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    prefix = "/threshold\\+paper"  # the method's name as one (escaped) entity path part
    assert sorted({k.split("/")[1] for k in rows if k != "/__properties"}) == [prefix[1:]]
    n = rows[f"{prefix}/truth/slip_mm"]  # control periods: touch, squeeze, lift, carry
    assert n > 4.0 / 0.004  # at least the 4.2 s movement at 250 Hz
    assert all(rows[f"{prefix}/pressure/finger{f}"] == n for f in range(3))
    assert rows[f"{prefix}/motor/load/finger0"] == n == rows[f"{prefix}/truth/grip_n"]
    assert 1 <= rows[f"{prefix}/command/finger0"] <= n
    assert rows[f"{prefix}/scene"] == -(-n // 25)  # 10 images a second of the 250 Hz loop
