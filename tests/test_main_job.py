"""The main job end to end (quick size): collect, train, evaluate, transport, report."""

import json

import numpy as np
import pytest

from slipkit.cli import main


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    assert main(["demo", "--quick", "--out", str(out)]) == 0
    (run,) = list(out.iterdir())
    return run


def test_run_folder_holds_config_report_and_plots(quick_run):
    doc = json.loads((quick_run / "config.json").read_text())
    assert (doc["command"], doc["task"]) == ("demo", "pivot")
    cfg = doc["config"]
    for key in (
        "world",
        "demonstrations",
        "dataset",
        "model",
        "train",
        "evaluation",
        "transport",
        "object_sets",
        "unseen",
        "calibration_objects",
    ):
        assert key in cfg, key
    report = (quick_run / "report.md").read_text()
    # the headline: the paper's row, the unseen-object conditions first, the bundled set
    assert "| paper (real UR5 + Robotiq, one object family) | 50% / 80% |" in report
    head = report[report.index("## Headline") : report.index("## 1.")]
    assert (
        head.index("**unseen objects**")
        < head.index("noise and latency x2")
        < head.index("bundled set 'in range'")
    )
    assert "corrective (two-stage, beyond the paper)" in report and "| model_corrective |" in report
    for png in (
        "model/horizon_errors.png",
        "model/predictions.png",
        "evaluation/final_error_histograms.png",
        "evaluation/angle_traces.png",
        "evaluation/error_vs_target.png",
        "evaluation/unseen_errors.png",
        "evaluation/unseen_x2_errors.png",
    ):
        assert (quick_run / png).stat().st_size > 5_000, png
        assert png in report
    # a trial video of every method, embedded in the report
    from slipkit.pivot.control.catalog import CONTROLLER_NAMES

    for method in CONTROLLER_NAMES:
        video = f"evaluation/videos/{method}-0.mp4"
        assert (quick_run / video).stat().st_size > 5_000 and f'<video src="{video}"' in report
    assert (quick_run / "dataset" / "meta" / "info.json").is_file()


def test_every_method_ran_on_the_same_trials(quick_run):
    rows = [
        json.loads(line)
        for line in (quick_run / "evaluation" / "trials.jsonl").read_text().splitlines()
    ]
    by_method = {}
    for r in rows:
        by_method.setdefault(r["method"], []).append((r["object_set"], r["seed"], r["target_deg"]))
    methods = sorted(by_method)
    assert methods == sorted(
        [
            "open_loop_timing",
            "reactive",
            "model_fixed_lookahead",
            "model_adaptive_lookahead",
            "model_corrective",
        ]
    )
    # the same trials for every method; the open-loop timing only on the bundled set
    cfg0 = json.loads((quick_run / "config.json").read_text())["config"]
    skipped = set(cfg0["unseen"]["skip_methods"])
    assert skipped == {"open_loop_timing"}
    trials = {
        m: sorted(t for t in v if m not in skipped or not t[0].startswith("unseen"))
        for m, v in by_method.items()
    }
    assert all(v == trials["model_corrective"] for m, v in trials.items() if m not in skipped)
    bundled = sorted(t for t in by_method["model_corrective"] if t[0] == "in_range")
    assert trials["open_loop_timing"] == bundled
    assert {r["object_set"] for r in rows} == {"in_range", "unseen", "unseen_x2"}
    # the unseen objects: drawn with evaluation seeds, never the calibration's (training) ones
    cfg = json.loads((quick_run / "config.json").read_text())["config"]
    calibration = {o["name"] for o in cfg["calibration_objects"]}
    unseen = {r["object"] for r in rows if r["object_set"] == "unseen"}
    assert len(unseen) == 8 and not unseen & calibration
    assert all(name.startswith("s80000_") for name in unseen)
    # the same draws (object, target, seed) at both noise and latency scales
    pairs = {
        s: sorted((r["object"], r["target_deg"], r["seed"]) for r in rows if r["object_set"] == s)
        for s in ("unseen", "unseen_x2")
    }
    assert pairs["unseen"] == pairs["unseen_x2"]
    lat = {
        s: np.mean([r["command_latency_s"] for r in rows if r["object_set"] == s]) for s in pairs
    }
    assert lat["unseen_x2"] > 1.8 * lat["unseen"]


def test_the_model_controllers_beat_the_baselines_even_at_quick_size(quick_run):
    summary = json.loads((quick_run / "evaluation" / "pivot_summary.json").read_text())
    inr = summary["sets"]["in_range"]
    # mean |error| of the trials that were not dropped; 20 trials per method at this size
    err = {m: v["overall"]["mean_abs_error_deg"] for m, v in inr.items()}
    # with the filtered touch estimate and the gravity-scaled grip the reactive baseline is
    # close to the look-ahead controllers on the bundled set (the full run's tables say by
    # how much); the corrective controller beats it, and every model beats the open loop
    assert err["model_corrective"] < err["reactive"] < 40.0, err
    for model in ("model_adaptive_lookahead", "model_fixed_lookahead", "model_corrective"):
        assert err[model] < err["open_loop_timing"], err
    assert inr["model_fixed_lookahead"]["overall"]["within_10_deg"] >= 0.5
    transport = json.loads((quick_run / "transport" / "transport_summary.json").read_text())
    assert transport["trials"] == 8 and transport["success_rate"] >= 0.375


def test_corrective_corrects_only_short_of_the_target_and_lands_closer(quick_run):
    cfg = json.loads((quick_run / "config.json").read_text())["config"]["evaluation"]["corrective"]
    rows = [
        json.loads(line)
        for line in (quick_run / "evaluation" / "trials.jsonl").read_text().splitlines()
    ]
    corr = [r for r in rows if r["method"] == "model_corrective"]
    assert corr and any(r["corrections"] > 0 for r in corr)
    for r in corr:
        assert r["corrections"] <= cfg["max_corrections"]
        # a correction starts only from a touch estimate at rest short of the target by
        # more than the tolerance: never after an overshoot
        rests = r["rest_estimates_deg"]
        if not r["dropped"] and not r.get("truncated"):
            # every stop was judged at rest: stage 1's, each correction's, each wrist turn's
            assert len(rests) == r["corrections"] + 1 + r["wrist_turns"]
            # the wrist turns only once slip control is over, at most max_wrist_deg in all
            assert r["wrist_turns"] <= cfg["max_wrist_turns"]
            assert abs(r["wrist_turn_deg"]) <= cfg["max_wrist_deg"] + 1e-9
        for rest in rests[: r["corrections"]]:
            assert r["target_deg"] - rest > cfg["tolerance_deg"]
    # physically (the true angle): the corrections bring the bar nearer the target than
    # stage 1 left it (its shortfall as touch saw it at rest), in most corrected trials
    corrected = [r for r in corr if r["corrections"] > 0 and not r["dropped"]]
    nearer = [abs(r["error_deg"]) < r["target_deg"] - r["rest_estimates_deg"][0] for r in corrected]
    assert len(corrected) >= 5 and np.mean(nearer) >= 0.8
    summary = json.loads((quick_run / "evaluation" / "pivot_summary.json").read_text())
    inr = summary["sets"]["in_range"]
    co, ad = inr["model_corrective"]["overall"], inr["model_adaptive_lookahead"]["overall"]
    assert co["median_abs_error_deg"] < ad["median_abs_error_deg"]
    assert co["within_5_deg"] >= ad["within_5_deg"]
