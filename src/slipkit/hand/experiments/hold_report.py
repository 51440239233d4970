"""The Markdown report, summary and plots of ``slipkit evaluate --task hold``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from slipkit.core.runs import write_json, write_text

__all__ = ["write_report", "report_from_run", "summarise"]


def _med(xs) -> float:
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return float(np.median(xs)) if xs else math.nan


def _fmt(x, spec=".1f") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, spec)


def _key(r: dict) -> str:
    return f"{r['object_name']}|{r['roll']}|{r['disturbance']}"


def summarise(rows: list[dict], minimum: dict, reachable: set | None = None) -> dict:
    """Headline numbers of one group of closed-loop trials. ``reachable``: the (condition,
    seed) pairs in which the oracle-driven reaction held the object."""
    rows = [r for r in rows if not r.get("touch_failed")]
    holdable = [r for r in rows if minimum.get(_key(r), {}).get("holdable")]
    reach = [r for r in rows if reachable is not None and (_key(r), r["seed"]) in reachable]
    lat = [x for r in rows for x in r["latencies_ms"]]
    found = [x for x in lat if not math.isnan(x)]
    steady_s = sum(r["steady_s"] for r in rows)
    motion_s = sum(r["motion_s"] for r in rows)
    ratios, final_ratios = [], []
    for r in holdable:
        need = minimum[_key(r)]["min_grip_n"]
        if need:
            ratios.append(r["peak_grip_n"] / need)
            if r["held"]:
                final_ratios.append(r["final_grip_n"] / need)
    return {
        "trials": len(rows),
        "holdable_trials": len(holdable),
        "held_share_holdable": (sum(r["held"] for r in holdable) / len(holdable))
        if holdable
        else math.nan,
        "reachable_trials": len(reach),
        "held_share_reachable": (sum(r["held"] for r in reach) / len(reach)) if reach else math.nan,
        "held_share_all": (sum(r["held"] for r in rows) / len(rows)) if rows else math.nan,
        "median_slip_mm": _med([r["max_slip_mm"] for r in rows]),
        "median_slip_held_mm": _med([r["max_slip_mm"] for r in rows if r["held"]]),
        "events": len(lat),
        "missed_events": len(lat) - len(found),
        "median_latency_ms": _med(found),
        "p90_latency_ms": float(np.percentile(found, 90)) if found else math.nan,
        "false_alarms_steady": sum(r["false_alarms_steady"] for r in rows),
        "false_alarms_steady_per_min": sum(r["false_alarms_steady"] for r in rows)
        / max(steady_s / 60, 1e-9),
        "false_alarms_motion_per_min": sum(r["false_alarms_motion"] for r in rows)
        / max(motion_s / 60, 1e-9),
        "steady_min": steady_s / 60,
        "motion_min": motion_s / 60,
        "median_peak_grip_n": _med([r["peak_grip_n"] for r in rows]),
        "median_peak_over_min": _med(ratios),
        "median_final_over_min_held": _med(final_ratios),
    }


def report_from_run(run: str | Path) -> Path:
    """Write report.md and summary.json again from a run folder's trials.jsonl (e.g. after
    Ctrl-C, or after the report's tables changed); plots that need traces are kept."""
    import json

    from slipkit.core.config import from_dict
    from slipkit.hand.experiments.hold import HoldConfig

    run = Path(run)
    cfg = from_dict(HoldConfig, json.loads((run / "config.json").read_text())["hold"])
    rows = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines() if line]
    old = json.loads((run / "summary.json").read_text()) if (run / "summary.json").exists() else {}
    squeeze = sorted((r for r in rows if r.get("split") == "squeeze"), key=lambda r: r["level"])
    recordings = [r for r in rows if r["kind"] == "fixed" and r.get("split") != "squeeze"]
    closed = [r for r in rows if r["kind"] == "closed"]
    extra = {
        "minimum": old.get("minimum", {}),
        "thresholds": old.get("thresholds"),
        "best": old.get("best_detector"),
        "squeeze": squeeze,
    }
    roc = {k: {"auc": v} for k, v in old.get("roc_auc", {}).items()}
    return write_report(run, cfg, recordings, closed, extra, roc, old.get("wall_time_s", 0.0))


def write_report(run: Path, cfg, recordings, closed, extra, roc, wall_s: float) -> Path:
    from slipkit.hand.plots import plot_roc, plot_sensor_traces, plot_slip_per_object

    minimum = extra.get("minimum", {})
    closed = [r for r in closed if not r.get("touch_failed")]
    methods = sorted({r["method"] for r in closed}, key=_method_order)
    by_method = {m: [r for r in closed if r["method"] == m] for m in methods}
    reachable = {
        (_key(r), r["seed"]) for r in closed if r["method"].startswith("oracle") and r["held"]
    }
    summary = {
        "squeeze_study": [
            {k: r.get(k) for k in ("level", "median_grip_n", "max_slip_mm", "held")}
            for r in extra.get("squeeze") or []
        ],
        "wall_time_s": wall_s,
        "recordings": len(recordings),
        "closed_loop_trials": len(closed),
        "thresholds": extra.get("thresholds"),
        "best_detector": extra.get("best"),
        "roc_auc": {k: v["auc"] for k, v in (roc or {}).items()},
        "minimum": minimum,
        "methods": {m: summarise(rs, minimum, reachable) for m, rs in by_method.items()},
        "by_roll": {
            m: {
                f"{roll:g}": summarise([r for r in rs if r["roll"] == roll], minimum, reachable)
                for roll in cfg.rolls_deg
            }
            for m, rs in by_method.items()
        },
        "by_object": {
            m: {
                o: summarise([r for r in rs if r["object_name"] == o], minimum, reachable)
                for o in sorted({r["object_name"] for r in rs})
            }
            for m, rs in by_method.items()
        },
        "by_disturbance": {
            m: {
                d: summarise([r for r in rs if r["disturbance"] == d], minimum, reachable)
                for d in cfg.disturbances
            }
            for m, rs in by_method.items()
        },
        "between_sensors": _between_sensors(by_method),
    }
    write_json(run / "summary.json", summary)
    plots = []
    if roc and all("fpr" in v for v in roc.values()):
        plots.append(plot_roc(roc, run / "roc.png"))
    elif (run / "roc.png").exists():
        plots.append(run / "roc.png")
    if closed:
        plots.append(plot_slip_per_object(closed, run / "slip_per_object.png"))
        traced = [r for r in closed if "trace" in r]
        traced.sort(key=lambda r: (r["object_name"], _method_order(r["method"])))
        pick = [
            r for r in traced if r["object_name"] == (traced[0]["object_name"] if traced else "")
        ]
        if pick:
            plots.append(plot_sensor_traces(pick, run / "sensor_traces.png"))
        elif (run / "sensor_traces.png").exists():
            plots.append(run / "sensor_traces.png")
    text = _markdown(cfg, summary, recordings, closed, plots, wall_s, extra)
    write_text(run / "report.md", text)
    print(f"  report: {run / 'report.md'}")
    return run / "report.md"


def _method_order(m: str) -> tuple:
    order = [
        "threshold+paper",
        "threshold(T=3)+paper",
        "fft+paper",
        "pattern+paper",
        "learned+paper",
        "mlp+paper",
        "oracle+paper",
    ]
    return (order.index(m) if m in order else len(order), m)


def _between_sensors(by_method: dict[str, list[dict]]) -> dict:
    """Latency of the first slip event when touch lay on a sensor vs between two."""
    out = {}
    for m, rs in by_method.items():
        on, between = [], []
        for r in rs:
            if not r["latencies_ms"] or r.get("contact_to_sensor_mm") is None:
                continue
            d, lat = r["contact_to_sensor_mm"], r["latencies_ms"][0]
            if isinstance(d, float) and math.isnan(d):
                continue
            (on if d < 2.75 else between).append(lat)
        out[m] = {
            "on_sensor_median_ms": _med(on),
            "between_median_ms": _med(between),
            "on_sensor_missed": sum(1 for x in on if math.isnan(x)),
            "between_missed": sum(1 for x in between if math.isnan(x)),
            "n_on": len(on),
            "n_between": len(between),
        }
    return out


def _row(m: str, s: dict) -> str:
    return (
        f"| {m} | {s['trials']} | {_fmt(100 * s['held_share_reachable'], '.0f')}% "
        f"({s['reachable_trials']}) | {_fmt(100 * s['held_share_holdable'], '.0f')}% "
        f"({s['holdable_trials']}) | {_fmt(100 * s['held_share_all'], '.0f')}% | "
        f"{_fmt(s['median_slip_mm'])} | {_fmt(s['median_latency_ms'], '.0f')} / "
        f"{_fmt(s['p90_latency_ms'], '.0f')} | {s['missed_events']}/{s['events']} | "
        f"{s['false_alarms_steady']} ({_fmt(s['false_alarms_steady_per_min'], '.2f')}/min) | "
        f"{_fmt(s['false_alarms_motion_per_min'], '.2f')} | {_fmt(s['median_peak_grip_n'], '.2f')} | "
        f"{_fmt(s['median_peak_over_min'], '.2f')} | {_fmt(s['median_final_over_min_held'], '.2f')} |"
    )


_HEADER = (
    "| method | trials | held (reachable trials) | held (holdable trials) | held (all) | median slip mm | latency ms "
    "median / p90 | missed events | false alarms, steady holds | false alarms/min, arm motion "
    "| median peak grip N | peak / minimum needed | final / minimum (held) |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def _markdown(cfg, summary, recordings, closed, plots, wall_s, extra) -> str:
    s = summary
    best = s.get("best_detector")
    lines = [
        "# Hold evaluation (paper 001): touch, slip detection, grip stabilisation",
        "",
        f"{s['recordings']} open-loop recordings and {s['closed_loop_trials']} closed-loop trials "
        f"in {wall_s:.0f} s. Hand orientations (roll about the grasp axis, 0 = fingers down): "
        f"{', '.join(f'{r:g}' for r in cfg.rolls_deg)} deg; disturbances: {', '.join(cfg.disturbances)}; "
        f"{cfg.trials} trial(s) per condition and method.",
        "",
        "Detector thresholds were calibrated on the training recordings (lowest value with no "
        "false alarm in a steady hold; 'threshold(T=...)' is the paper's detector at a fixed, "
        "uncalibrated low T): "
        + ", ".join(f"{k} {v:.3g}" for k, v in (s["thresholds"] or {}).items())
        + ". ROC AUC on the held-out recordings: "
        + ", ".join(f"{k} {v:.3f}" for k, v in s["roc_auc"].items())
        + f". Best (pattern, learned or mlp, by AUC): **{best}**.",
        "",
        "## Side by side",
        "",
        "'Holdable': some fixed grip in the recordings held the object in that condition. "
        "'Reachable': the same trial (condition and seed) was held by the oracle reaction, the "
        "true slip label without delay driving the paper's tightening: the hand's motors, "
        "reacting from a touch grip, can physically catch the object there. Latency: from the true slip onset (object speed in "
        "the hand > 5 mm/s) to the first alarm. Peak / minimum: the trial's peak grip force over "
        "the least fixed grip force that held the object in that condition; final: the grip "
        "force at the end of a held trial over the same minimum.",
        "",
        _HEADER,
    ]
    for m, ms in s["methods"].items():
        lines.append(_row(m, ms))
    lines += ["", "## Orientation (the paper: the threshold method depends on it)", ""]
    lines.append(
        "| method | "
        + " | ".join(f"roll {r:g}: held / latency ms / missed" for r in cfg.rolls_deg)
        + " |"
    )
    lines.append("|---|" + "---|" * len(cfg.rolls_deg))
    for m, per in s["by_roll"].items():
        cells = [
            f"{_fmt(100 * v['held_share_reachable'], '.0f')}% / {_fmt(v['median_latency_ms'], '.0f')} / "
            f"{v['missed_events']}/{v['events']}"
            for v in per.values()
        ]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += ["", "## Per object", ""]
    objs = sorted({o for per in s["by_object"].values() for o in per})
    lines.append(
        "| method | " + " | ".join(f"{o}: held / median slip mm / latency ms" for o in objs) + " |"
    )
    lines.append("|---|" + "---|" * len(objs))
    for m, per in s["by_object"].items():
        cells = [
            f"{_fmt(100 * per[o]['held_share_reachable'], '.0f')}% / {_fmt(per[o]['median_slip_mm'])} / "
            f"{_fmt(per[o]['median_latency_ms'], '.0f')}"
            if o in per
            else "-"
            for o in objs
        ]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += ["", "## Per disturbance", ""]
    lines.append(
        "| method | "
        + " | ".join(f"{d}: held / latency ms / missed" for d in cfg.disturbances)
        + " |"
    )
    lines.append("|---|" + "---|" * len(cfg.disturbances))
    for m, per in s["by_disturbance"].items():
        cells = [
            f"{_fmt(100 * v['held_share_reachable'], '.0f')}% / {_fmt(v['median_latency_ms'], '.0f')} / "
            f"{v['missed_events']}/{v['events']}"
            for v in per.values()
        ]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += _squeeze_section(s["minimum"], closed, extra.get("squeeze") or [])
    lines += ["", "## Contact between two sensors (the paper: slow reaction)", ""]
    lines.append(
        "First slip event of each trial, split by the distance from the touch contact to the "
        "nearest proximal sensor (pitch 11 mm; 'between' = more than 2.75 mm, a quarter pitch)."
    )
    lines.append("")
    lines.append(
        "| method | on a sensor: median ms (missed / n) | between sensors: median ms (missed / n) |"
    )
    lines.append("|---|---|---|")
    for m, b in s["between_sensors"].items():
        lines.append(
            f"| {m} | {_fmt(b['on_sensor_median_ms'], '.0f')} ({b['on_sensor_missed']}/{b['n_on']}) | "
            f"{_fmt(b['between_median_ms'], '.0f')} ({b['between_missed']}/{b['n_between']}) |"
        )
    lines += ["", "## Minimum grip per condition (recordings)", ""]
    lines.append(
        "| object | roll | disturbance | holdable | least squeeze rad | its grip force N |"
    )
    lines.append("|---|---|---|---|---|---|")
    for key, v in sorted(s["minimum"].items()):
        o, r, d = key.split("|")
        lines.append(
            f"| {o} | {float(r):g} | {d} | {'yes' if v['holdable'] else 'no'} | "
            f"{_fmt(v['min_level_rad'], '.2f')} | {_fmt(v['min_grip_n'], '.2f')} |"
        )
    lines += ["", "## Done-when check", ""]
    lines += _done_when(s, best)
    if plots:
        lines += ["", "## Plots", ""]
        lines += [f"![{p.stem}]({p.name})" for p in plots]
    return "\n".join(lines) + "\n"


def _squeeze_section(minimum: dict, closed: list[dict], squeeze: list[dict]) -> list[str]:
    lines = ["", "## Tightening can push the object out (the paper: a rigid sphere)", ""]
    if squeeze:
        name = squeeze[0]["object_name"]
        lines.append(
            f"Squeeze-out study: the sphere held further out ({name}: its contacts lie near the "
            "proximal links' ends, beyond its equator), fingers horizontal, gravity; one "
            "recording per fixed squeeze:"
        )
        lines.append("")
        lines.append("| squeeze rad | grip force N | largest slip mm | kept |")
        lines.append("|---|---|---|---|")
        for r in squeeze:
            if r.get("touch_failed"):
                lines.append(f"| {r['level']:g} | - | - | touch failed |")
                continue
            lines.append(
                f"| {r['level']:g} | {r['median_grip_n']:.2f} | {r['max_slip_mm']:.1f} | "
                f"{'yes' if r['held'] else 'no (lost)'} |"
            )
        lines.append("")
    lines.append(
        "Recordings: the largest slip (mm) under each fixed squeeze. A row whose slip grows "
        "again at the larger squezes is an object that tightening pushes out rather than secures."
    )
    lines.append("")
    levels = sorted({lv for v in minimum.values() for lv in v["slip_by_level_mm"]}, key=float)
    lines.append(
        "| object | roll | disturbance | "
        + " | ".join(f"{lv} rad" for lv in levels)
        + " | grows past the minimum |"
    )
    lines.append("|---|---|---|" + "---|" * len(levels) + "---|")
    for key, v in sorted(minimum.items()):
        o, r, d = key.split("|")
        slips = [v["slip_by_level_mm"].get(lv) for lv in levels]
        held = [v["held_by_level"].get(lv) for lv in levels]
        grows = "-"
        if v["holdable"]:
            i0 = levels.index(f"{v['min_level_rad']:g}")
            after = [x for x in slips[i0:] if x is not None]
            grows = (
                f"+{max(after) - after[0]:.1f} mm"
                if after and max(after) - after[0] > 1.0
                else "no"
            )
        cells = [
            ("lost" if h is False else _fmt(x)) if x is not None else "-"
            for x, h in zip(slips, held, strict=True)
        ]
        lines.append(f"| {o} | {float(r):g} | {d} | " + " | ".join(cells) + f" | {grows} |")
    return lines


def _done_when(s: dict, best: str | None) -> list[str]:
    out = []
    cand = [m for m in s["methods"] if best and m.startswith(best)]
    for m in ["threshold+paper", *[k for k in s["methods"] if k.startswith("threshold(")], *cand]:
        if m not in s["methods"]:
            continue
        v = s["methods"][m]
        ok_hold = v["held_share_reachable"] >= 0.95
        ok_lat = v["median_latency_ms"] <= 30.0
        ok_fa = v["false_alarms_steady"] == 0
        out.append(
            f"- {m}: held {_fmt(100 * v['held_share_reachable'], '.0f')}% of reachable trials "
            f"({_fmt(100 * v['held_share_holdable'], '.0f')}% of fixed-grip holdable ones) "
            f"({'meets' if ok_hold else 'misses'} >= 95%), median latency "
            f"{_fmt(v['median_latency_ms'], '.0f')} ms ({'meets' if ok_lat else 'misses'} <= 30 ms), "
            f"{v['false_alarms_steady']} false alarms in {v['steady_min']:.1f} min of steady holds "
            f"({'meets' if ok_fa else 'misses'} none)."
        )
    return out
