"""Flex reference objects (slipkit.hand.flex_reference): force-compression curves and speed.

Squeezes the three reference shapes (cylinder 50 mm diameter x 100 mm, sphere 56 mm,
box 40 x 64 x 80 mm with 64 mm along y) between two proximal-link-sized pads at
1, 2, 5, 10 and 20 N, for Young's moduli 3e4, 1e5, 3e5 and 1e6 Pa, with the chosen flex
settings (trilinear dofs, cellcount 2, 13 points along the longest axis, discrete
integrator, 1 ms step); the same at cellcount 3 (refinement check) and the rigid baseline
(the same shapes as rigid geoms: contact softness alone). Fits the secant stiffness at
10 N to k = c_shape * E * L_ref (L_ref = 50 mm).

Writes src/slipkit/hand/flex_reference_curves.json (the raw table the tests compare
against) and benchmarks/results/flex_reference.json, and prints markdown tables.
Usage: python benchmarks/bench_flex_reference.py [--quick]
"""

from __future__ import annotations

import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from _common import machine, write_result  # noqa: E402
from slipkit.hand.flex_reference import (  # noqa: E402
    REFERENCE_CURVES_PATH,
    FlexObjectSpec,
    rigid_object_xml,
    squeeze_curve,
)

FORCES_N = (1.0, 2.0, 5.0, 10.0, 20.0)
MODULI_PA = (3e4, 1e5, 3e5, 1e6)
L_REF_M = 0.05
SHAPES = {
    "cylinder": dict(diameter_mm=50.0, length_mm=100.0),
    "sphere": dict(diameter_mm=56.0),
    "box": dict(width_mm=40.0, height_mm=64.0, length_mm=80.0),
}


def curve(spec: FlexObjectSpec) -> dict:
    r = squeeze_curve(spec.xml(), FORCES_N, size_along_y_mm=spec.size_along_y_mm)
    return {
        "shape": spec.shape,
        "youngs_modulus_pa": spec.youngs_modulus_pa,
        "dof": spec.dof,
        "cellcount": spec.cellcount,
        "points_per_axis": spec.points_per_axis,
        "size_along_y_mm": spec.size_along_y_mm,
        "force_n": r["force_n"],
        "compression_mm": [round(c, 4) for c in r["compression_mm"]],
        "measured_force_plus_n": [round(f, 4) for f in r["force_plus_n"]],
        "measured_force_minus_n": [round(f, 4) for f in r["force_minus_n"]],
        "flex_contact_force_n": [
            round((a + b) / 2, 4)
            for a, b in zip(r["flex_force_plus_n"], r["flex_force_minus_n"], strict=True)
        ],
        "settle_s": r["settle_s"],
        "settled": r["settled"],
        "max_center_drift_mm": round(max(abs(d) for d in r["center_drift_mm"]), 5),
        "ms_per_step": round(r["ms_per_step"], 4),
        "nv": r["nv"],
    }


def secant(rec: dict, force: float) -> float:
    i = rec["force_n"].index(force)
    return force / rec["compression_mm"][i]  # N/mm


def fit(records: list[dict], force: float) -> dict:
    """k = c E L_ref through the origin, minimizing relative error (log-space mean)."""
    ks = np.array([secant(r, force) * 1e3 for r in records])  # N/m
    el = np.array([r["youngs_modulus_pa"] * L_REF_M for r in records])
    c = float(np.exp(np.mean(np.log(ks / el))))
    rel = np.abs(c * el / ks - 1.0)
    return {"c_shape": round(c, 4), "worst_rel_error": round(float(rel.max()), 3)}


def fit_series(records: list[dict], rigid_mm: list[float], force: float) -> dict:
    """1/k = 1/(c E L_ref) + s_contact, s_contact = rigid-baseline compression / force."""
    s_c = rigid_mm[FORCES_N.index(force)] / force  # mm/N
    ks = np.array([secant(r, force) * 1e3 for r in records])
    el = np.array([r["youngs_modulus_pa"] * L_REF_M for r in records])
    bulk = 1.0 / (1.0 / ks - s_c * 1e-3)  # N/m, contact compliance removed
    c = float(np.exp(np.mean(np.log(bulk / el))))
    pred = 1.0 / (1.0 / (c * el) + s_c * 1e-3)
    rel = np.abs(pred / ks - 1.0)
    return {"c_shape": round(c, 4), "worst_rel_error": round(float(rel.max()), 3)}


def fit_power(records: list[dict], force: float) -> dict:
    """k = k_1e5 * (E / 1e5 Pa) ** a (least squares in log space)."""
    ks = np.array([secant(r, force) for r in records])
    es = np.array([r["youngs_modulus_pa"] for r in records])
    a, b = np.polyfit(np.log(es / 1e5), np.log(ks), 1)
    rel = np.abs(np.exp(b + a * np.log(es / 1e5)) / ks - 1.0)
    return {
        "k_at_1e5_n_per_mm": round(float(np.exp(b)), 3),
        "exponent": round(float(a), 3),
        "worst_rel_error": round(float(rel.max()), 3),
    }


def main() -> None:
    quick = "--quick" in sys.argv
    moduli = MODULI_PA[:2] if quick else MODULI_PA
    t0 = time.perf_counter()
    chosen, refined, rigid = [], [], {}
    for shape, size in SHAPES.items():
        for e in moduli:
            chosen.append(curve(FlexObjectSpec(shape=shape, youngs_modulus_pa=e, **size)))
            refined.append(
                curve(FlexObjectSpec(shape=shape, youngs_modulus_pa=e, cellcount=3, **size))
            )
            print(f"{shape} E={e:g} done ({time.perf_counter() - t0:.0f} s)", flush=True)
        size_y = size.get("height_mm", size.get("diameter_mm"))
        rigid_r = {}
        for integ in ("discrete", "implicitfast"):
            r = squeeze_curve(
                rigid_object_xml(shape, **size), FORCES_N, size_along_y_mm=size_y, integrator=integ
            )
            rigid_r[integ] = {
                "compression_mm": [round(c, 4) for c in r["compression_mm"]],
                "measured_force_plus_n": [round(f, 4) for f in r["force_plus_n"]],
                "ms_per_step": round(r["ms_per_step"], 4),
            }
        rigid[shape] = rigid_r

    fits = {}
    for shape in SHAPES:
        recs = [r for r in chosen if r["shape"] == shape]
        rmm = rigid[shape]["discrete"]["compression_mm"]
        fits[shape] = {
            "at_5N": fit(recs, 5.0),
            "at_10N": fit(recs, 10.0),
            "series_contact_at_5N": fit_series(recs, rmm, 5.0),
            "series_contact_at_10N": fit_series(recs, rmm, 10.0),
            "power_at_5N": fit_power(recs, 5.0),
            "power_at_10N": fit_power(recs, 10.0),
        }

    table = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(f"mujoco {mujoco.__version__}"),
        "harness": (
            "squeeze_curve: two pads (box half-sizes 31 x 6 x 10 mm, hand contact), slide "
            "joints along y with 20 N s/m damping, equal and opposite motors, gravity off, "
            "integrator discrete, timestep 1 ms, elliptic cone impratio 100, each level held "
            ">= 0.3 s and until the pads move < 0.2 mm/s"
        ),
        "forces_n": list(FORCES_N),
        "chosen": {"dof": "trilinear", "cellcount": 2, "points_per_axis": 13},
        "curves": chosen,
        "refined_cellcount3": refined,
        "rigid_baseline": rigid,
        "fit_k_equals_c_E_Lref": {"L_ref_m": L_REF_M, **fits},
    }
    if not quick:
        REFERENCE_CURVES_PATH.write_text(json.dumps(table, indent=1) + "\n")

    print(
        "\n| shape | E (Pa) | "
        + " | ".join(f"{f:g} N" for f in FORCES_N)
        + " | k5 | k10 | ms/step |"
    )
    print("|---|---|" + "---|" * (len(FORCES_N) + 3))
    for r in chosen:
        cells = " | ".join(f"{c:.2f}" for c in r["compression_mm"])
        print(
            f"| {r['shape']} | {r['youngs_modulus_pa']:.0e} | {cells} | {secant(r, 5.0):.2f} "
            f"| {secant(r, 10.0):.2f} | {r['ms_per_step']:.2f} |"
        )
    print("\nrefined (cellcount 3):")
    for r in refined:
        cells = " | ".join(f"{c:.2f}" for c in r["compression_mm"])
        print(f"| {r['shape']} | {r['youngs_modulus_pa']:.0e} | {cells} | {r['ms_per_step']:.2f} |")
    print("\nrigid baseline:")
    for shape, rr in rigid.items():
        for integ, r in rr.items():
            cells = " | ".join(f"{c:.3f}" for c in r["compression_mm"])
            print(f"| {shape} | {integ} | {cells} | {r['ms_per_step']:.4f} |")
    print("\nfits:")
    for shape, f in fits.items():
        print(shape, json.dumps(f))
    worst_force = max(
        abs(f - r["force_n"][i]) / r["force_n"][i]
        for r in chosen
        for i, f in enumerate(r["flex_contact_force_n"])
    )
    result = {
        "date": table["date"],
        "machine": table["machine"],
        "wall_s": time.perf_counter() - t0,
        "ms_per_step_median_chosen": float(np.median([r["ms_per_step"] for r in chosen])),
        "ms_per_step_max_chosen": float(max(r["ms_per_step"] for r in chosen)),
        "ms_per_step_median_cellcount3": float(np.median([r["ms_per_step"] for r in refined])),
        "worst_flex_force_rel_error": round(worst_force, 4),
        "max_center_drift_mm": max(r["max_center_drift_mm"] for r in chosen),
        "all_settled": all(all(r["settled"]) for r in chosen),
        "fits": fits,
    }
    write_result("flex_reference", result, width=32)


if __name__ == "__main__":
    main()
