"""Section renderers over the pivot summaries: the evaluation tables and the main job's report.

Every number comes from a summary dataclass
(:class:`~slipkit.pivot.experiments.summary.PivotSummary`,
:class:`~slipkit.pivot.experiments.summary.TransportSummary`), the training metrics or the
run's config; tables are :func:`slipkit.core.report.markdown_table`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from slipkit.core.report import markdown_table
from slipkit.pivot.control.catalog import CONTROLLER_NAMES
from slipkit.pivot.experiments.episode import START_DEG
from slipkit.pivot.experiments.summary import PAPER, MethodSummary, PivotSummary, TransportSummary

__all__ = ["pivot_tables", "MainReportInputs", "main_report"]

_COUNT_WORDS = {1: "one", 2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven"}


def _deg(x: float) -> str:
    return "drop" if x >= 1e8 else f"{x:.1f}"


def _overall_row(m: str, o: MethodSummary) -> list[str]:
    return [
        m,
        f"{o.within_5_deg:.0%}",
        f"{o.within_10_deg:.0%}",
        f"{o.mean_abs_error_deg:.1f} / {_deg(o.median_abs_error_deg)} / {_deg(o.p90_abs_error_deg)}",
        f"{o.drops}/{o.trials}",
        f"{o.median_time_to_rest_s:.2f}",
        f"{o.median_open_to_rest_s:.2f}",
        f"{o.mean_corrections:.2f} ({o.corrected_share:.0%})",
    ]


def _family_table(per) -> str:
    families = list(next(iter(per.values())).per_family)
    if len(families) < 2:
        return ""
    return (
        "\n\nPer object family (shape, mass: light < 0.15 kg <= medium < 0.3 kg <= heavy):\n\n"
        + markdown_table(
            ["method", *(f"{f}: +-5 / +-10 (drops/trials)" for f in families)],
            (
                [
                    m,
                    *(
                        f"{v.within_5_deg:.0%} / {v.within_10_deg:.0%} ({v.drops}/{v.trials})"
                        for v in d.per_family.values()
                    ),
                ]
                for m, d in per.items()
            ),
        )
    )


def _set_tables(set_name: str, per, infeasible: int = 0) -> str:
    # methods that did not run on this set (unseen.skip_methods) have no rows
    per = {m: d for m, d in per.items() if d.overall.trials > 0} or per
    header = [
        "method",
        "within +-5 deg",
        "within +-10 deg",
        "mean / median / p90 abs error (deg)",
        "drops",
        "time to rest after the (first) re-close (s)",
        "opening to rest (s)",
        "corrections: mean (share of trials)",
    ]
    paper = ["paper (DPM, real robot)", f"{PAPER.within_5_deg:.0%}", f"{PAPER.within_10_deg:.0%}"]
    rows = [paper + ["-"] * 5] + [_overall_row(m, d.overall) for m, d in per.items()]
    targets = list(next(iter(per.values())).per_target)
    per_target = markdown_table(
        ["method", *(f"{t} deg: +-5 / +-10" for t in targets)],
        (
            [m, *(f"{v.within_5_deg:.0%} / {v.within_10_deg:.0%}" for v in d.per_target.values())]
            for m, d in per.items()
        ),
    )
    title = f"**Objects {set_name.replace('_', ' ')}**"
    if infeasible:
        title += (
            f" ({infeasible} trials left out: the fully closed gripper cannot hold the "
            "object at their target, by the validated friction law)"
        )
    tables = f"{title}\n\n{markdown_table(header, rows)}\n\n{per_target}"
    return tables + _family_table(per)


def pivot_tables(summary: PivotSummary) -> str:
    """The pivot evaluation's tables: overall, per target and per object family, for
    every object set."""
    return "\n" + "\n\n".join(
        _set_tables(n, per, summary.infeasible.get(n, 0)) for n, per in summary.sets.items()
    )


@dataclass(frozen=True)
class MainReportInputs:
    """Everything the main job's report renders."""

    config: Any  # the MainJobConfig
    metrics: dict[str, Any]  # the training metrics (metrics.json)
    horizon_text: str  # model/horizon_errors.txt
    pivot: PivotSummary
    transport: TransportSummary
    timings: dict[str, float]


def _title(r: MainReportInputs) -> str:
    t = r.timings
    return f"""# slipkit main job: active slip control with a deep predictive model (paper 000)

Simulated Robotiq 2F-85-class gripper with two 4x7 tactile pads and dynamic sensors, bar
pivoting under gravity. Everything below was produced by this run (`config.json` repeats it).
Wall time: {t["total_s"]:.0f} s (collect {t["collect_s"]:.0f} s, train {t["train_s"]:.0f} s,
evaluate {t["evaluate_s"]:.0f} s, transport {t["transport_s"]:.0f} s)."""


_HEADLINE_METHODS = (
    ("model_fixed_lookahead", "fixed look-ahead (paper's controller)"),
    ("model_adaptive_lookahead", "adaptive look-ahead"),
    ("model_corrective", "corrective (two-stage, beyond the paper)"),
    ("reactive", "reactive (no model)"),
)


def _cell(o: MethodSummary) -> str:
    return f"{o.within_5_deg:.0%} / {o.within_10_deg:.0%} ({o.drops} drops)"


def _slip_cell(o: MethodSummary) -> str:
    return f"{o.slip_within_5_deg:.0%} / {o.slip_within_10_deg:.0%} (wrist: {o.wrist_share:.0%})"


def _condition_label(r: MainReportInputs, name: str) -> str:
    u = r.config.unseen
    lo, hi = r.config.evaluation.random_targets_deg
    n = r.pivot.sets[name]["model_corrective"].overall.trials
    left = r.pivot.infeasible.get(name, 0)
    out = f" ({left} infeasible left out)" if left else ""
    if name == "unseen":
        return f"**unseen objects**: {n} trials, {u.objects} sampled objects, targets {lo:g}-{hi:g} deg{out}"
    if name.startswith("unseen_x"):
        return f"unseen objects, noise and latency x{name[len('unseen_x') :]}: {n} trials{out}"
    n_t = len(r.config.evaluation.targets_deg)
    return f"bundled set '{name.replace('_', ' ')}': {n} trials, {n_t} targets{out}"


def _headline(r: MainReportInputs) -> str:
    sets = r.pivot.sets
    order = [n for n in sets if n.startswith("unseen")] + [
        n for n in sets if not n.startswith("unseen")
    ]
    paper = f"{PAPER.within_5_deg:.0%} / {PAPER.within_10_deg:.0%}"
    rows = [["paper (real UR5 + Robotiq, one object family)", paper, "-", "-", "-", "-"]]
    rows += [
        [_condition_label(r, name)]
        + [_cell(sets[name][m].overall) for m, _ in _HEADLINE_METHODS]
        + [_slip_cell(sets[name]["model_corrective"].overall)]
        for name in order
    ]
    table = markdown_table(
        [
            "within +-5 / +-10 deg (drops)",
            *(label for _, label in _HEADLINE_METHODS),
            "corrective: slip control alone, before the wrist recovery (share of trials the wrist turned)",
        ],
        rows,
    )
    figures = "\n".join(
        f"![final error against the target, objects {n.replace('_', ' ')}](evaluation/{n}_errors.png)"
        for n in order
        if n.startswith("unseen")
    )
    first = sets[order[0]]["model_corrective"].overall
    ev = r.config.evaluation
    lat = "-".join(f"{x * 1e3:g}" for x in ev.command_latency_s)
    sens = "-".join(f"{x:g}" for x in ev.sensing_delay_steps)
    t = r.transport
    return f"""## Headline, next to the paper

{table}

The paper's 50% / 80% is its fixed look-ahead controller on its one object family. Command
latency {lat} ms, sensing delay {sens} steps, sensor noise, start angle randomised; every
controller finds its opening by touch (no preset force). Infeasible: the fully closed
gripper cannot hold the object still at that target (validated friction law), reported
apart. Corrective, first condition: median {first.median_open_to_rest_s:.2f} s from the
opening to rest. Transport (carry while it slips to horizontal): **{t.success_rate:.0%}** of
{t.trials} within +-{t.config.success_tol_deg:g} deg, {t.drops} drops (paper:
{PAPER.transport_success:.0%}).

{figures}"""


def _demo_source(demo) -> str:
    """Where the demonstrations' objects came from, in words."""
    if demo.objects == "distribution":
        return f"the paper's protocol on {demo.n_objects} objects of the object distribution"
    if demo.objects == "paper":
        return "the paper's protocol on its one object family"
    return f"the paper's protocol on the {demo.objects} objects"


def _model_section(r: MainReportInputs) -> str:
    ds = r.config.dataset
    split = "/".join(
        f"{x * 100:.0f}"
        for x in (ds.train_fraction, ds.val_fraction, 1.0 - ds.train_fraction - ds.val_fraction)
    )
    by = "by whole demonstrations" if ds.split == "episodes" else "by random samples"
    return f"""## 1. Demonstrations and the model

{r.config.demonstrations.episodes} demonstrations ({_demo_source(r.config.demonstrations)}), {sum(r.metrics["samples"].values())} samples;
{split} split {by}; labels: {ds.label}. Test RMSE per horizon step
against the two touch-only baselines:

```
{r.horizon_text}
```

![per-horizon error](model/horizon_errors.png)
![predictions](model/predictions.png)"""


def _stopping_section(r: MainReportInputs) -> str:
    fit = r.pivot.lookahead_fit
    shifts = ", ".join(
        f"{t:.0f} deg: {k:+.1f}"
        for t, k in zip(fit.shift_targets_deg, fit.shift_steps, strict=True)
    )
    return f"""## 2. Stopping at a target angle

Look-ahead calibrated from trials: adaptive = {fit.intercept_steps:.2f} steps
+ {fit.slope_steps_per_deg_s * 100:.2f} steps per 100 deg/s of predicted speed
+ {fit.delay_steps_per_s * 0.01:.2f} steps per 10 ms of the loop delay the controller
measures online (opening command -> pressure drop) + a correction per target interpolated in
{shifts} steps;
fixed = {fit.fixed_steps:.2f} steps.
{pivot_tables(r.pivot)}

![final error histograms](evaluation/final_error_histograms.png)
![angle traces](evaluation/angle_traces.png)
![error vs target](evaluation/error_vs_target.png)
{trial_videos(r.config.evaluation.videos, "evaluation/videos")}{_unseen_videos(r)}"""


def _unseen_videos(r: MainReportInputs) -> str:
    """The unseen benchmark's first trial as a video per method it runs."""
    u = r.config.unseen
    if u.objects == 0 or r.config.evaluation.videos < 1:
        return ""
    folder = "evaluation/unseen/videos"
    rows = [
        f'- {m}: <video src="{folder}/{m}-0.mp4" controls width="400"></video> '
        f"[trial 1]({folder}/{m}-0.mp4)"
        for m in CONTROLLER_NAMES
        if m not in u.skip_methods
    ]
    return (
        "\n\nThe unseen-object benchmark's first trial (an object no file of the project "
        "holds):\n\n" + "\n".join(rows)
    )


def trial_videos(n: int, folder: str) -> str:
    """The evaluation's trial videos (``media.write_trial_media``), ``n`` per method."""
    if n < 1:
        return ""
    rows = [
        f"- {m}: " + " ".join(f'<video src="{folder}/{m}-{k}.mp4" controls width="400"></video> '
                             f"[trial {k + 1}]({folder}/{m}-{k}.mp4)" for k in range(n))
        for m in CONTROLLER_NAMES
    ]  # fmt: skip
    return (
        "\nTrial videos (the first trial of each shown target, in-range set; the scene and both "
        "taxel pads, colour 0 to the firm hold's highest pressure):\n\n" + "\n".join(rows)
    )


def _corrective_section(r: MainReportInputs) -> str:
    c = r.pivot.corrective
    inr = r.pivot.sets[next(iter(n for n in r.pivot.sets if not n.startswith("unseen")))]
    co, ad = inr["model_corrective"].overall, inr["model_adaptive_lookahead"].overall
    out = r.pivot.sets.get("out_of_range")
    tail = ""
    if out is not None:
        co_out, ad_out = out["model_corrective"].overall, out["model_adaptive_lookahead"].overall
        tail = (
            f"Out of range: {co_out.within_5_deg:.0%} / {co_out.within_10_deg:.0%} within +-5 / "
            f"+-10 deg (adaptive: {ad_out.within_5_deg:.0%} / {ad_out.within_10_deg:.0%}), "
            f"{co_out.drops} drops."
        )
    return f"""### The corrective controller (beyond the paper)

Stage 1 is the adaptive look-ahead aimed short of the target by the larger of
{c.margin_deg:g} deg and {c.margin_steps:g} control periods at the
predicted speed. Once touch says the bar rests, the touch estimate of the resting angle
(never the simulator's) decides: more than {c.tolerance_deg:g} deg short of the target, it
opens again gently (the grip offset beyond the fingers' measured position that let stage
1 slip, scaled by the gravity torque sin(rest) / sin(slip start), then looser as
exp(-t / {c.loosen_time_constant_s:g} s) while touch sees no turn, never below a grip at
which the drop guard caught a slide) and re-closes when the touch estimate (median of
{c.smooth_frames} frames) + its speed x lead reaches the target (lead {c.lead_s:g} s x
max(sin(angle), 0.3) plus the loop delay measured online beyond {c.reference_delay_s:g} s,
updated from each correction); at most {c.max_corrections} corrections, none after an
overshoot, none when stage 1 neither turned nor slid, none after
{c.max_drop_risks} drop-guard re-closes; while a correction turns faster than
{c.max_correction_speed_deg_s:g} deg/s its grip tightens (by exp(dt / {c.governor_time_constant_s:g} s) per
period). Then the wrist recovery{_wrist_words(c)} In range: {co.within_5_deg:.0%} within
+-5 deg, {co.within_10_deg:.0%} within +-10 deg (bundled set), {co.mean_corrections:.2f} corrections per trial on average
({co.corrected_share:.0%} of trials corrected), {co.drops} drops, median {co.median_open_to_rest_s:.2f} s from
the opening to rest (adaptive: {ad.median_open_to_rest_s:.2f} s).
{tail}"""


def _wrist_words(c) -> str:
    if not c.wrist_recovery:
        return " is off."
    return f""": when the touch estimate at rest is more than
{c.wrist_tolerance_deg:g} deg off the target (short, or past it: gravity turns one way only), the
grip stays closed and the end-effector turns about the grasp axis by the difference at
{c.wrist_speed_deg_s:g} deg/s (at most {c.max_wrist_turns} turns, {c.max_wrist_deg:g} deg in
all), the object with it: the target is its angle to the floor, the paper's frame. The
headline's last column scores the same trials where slip control ended."""


def _left_out(n: int) -> str:
    if not n:
        return ""
    return f" ({n} left out: the closed gripper cannot hold their object at 90 deg)"


def _transport_section(r: MainReportInputs) -> str:
    t, c = r.transport, r.transport.config
    return f"""## 3. Dynamic transport

The arm carries the object ({t.trials} trials; controller `{c.controller}`, whose protocol
never loosens while the arm accelerates)
{c.distance_m[0]:g}-{c.distance_m[1]:g} m with {c.accel_m_s2[0]:g}-{c.accel_m_s2[1]:g} m/s^2
while it slips
from near vertical ({START_DEG:g} deg) to horizontal; success = within +-{c.success_tol_deg:g} deg of
90 deg and not dropped: **{t.success_rate:.0%}** of {t.trials}{_left_out(t.infeasible)} (paper: {t.paper_success_rate:.0%});
median |error| {t.median_abs_error_deg:.1f} deg, drops {t.drops}. Slip control alone, scored
before the wrist recovery: {t.slip_success_rate:.0%} (the wrist turned in {t.wrist_share:.0%}).
"""


def main_report(r: MainReportInputs) -> str:
    """The main job's ``report.md``."""
    sections = (_title, _headline, _model_section, _stopping_section, _corrective_section)
    return "\n\n".join(s(r) for s in sections) + "\n\n" + _transport_section(r)
