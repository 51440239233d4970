"""PPO (stable-baselines3) trained on slipkit/Pivot-v0, evaluated against the reactive baseline.

Trains PPO with default hyper-parameters (normalised observations and actions, random targets
30..170 deg, episodes capped at ``--episode-steps``) for ``--steps`` environment steps, then
runs the deterministic policy, the reactive baseline (the evaluation's touch-only
controller) and, with ``--model``, the DPM controllers (``--calibration``: an evaluation
run's ``calibration.json`` for the adaptive and the corrective one) on the same
``--trials`` seeded episodes through the same environment, and reports the share of
episodes that end at rest within +-5 / +-10 deg, drops and the mean return. Writes
benchmarks/results/ppo_pivot.json (numbers for BENCHMARKS.md, next to the DPM controllers).

    .venv/bin/python benchmarks/bench_ppo.py [--steps 200000] [--trials 50] \
        [--model model.onnx --calibration run/evaluation/calibration.json]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

from _common import machine, write_result  # noqa: E402


def _run(env, seed: int, act) -> dict:
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(act(obs, info))
        total, steps = total + r, steps + 1
        if term or trunc:
            break
    u = env.unwrapped
    err = abs(info["angle_deg"] - u.target)
    return {"return": total, "error_deg": err, "dropped": bool(info["dropped"]), "steps": steps}


def _controller_policy(env, build):
    """A slipkit controller through the same environment: a fresh one each episode (reset
    as the evaluation resets it: target, start angle, the opening found by touch), its
    closing commands as the agent's normalised action (the last command held)."""
    u = env.unwrapped
    state = {}

    def act(obs, info):
        if u.steps == 0:
            state["ctrl"] = build()
            state["ctrl"].reset(u.target, initial_deg=10.0)
            state["g"] = float(u.world.closing_for_force(u.world.config.hold_force_n))
        a = state["ctrl"].step(u.observation)
        if a.command is not None:
            state["g"] = float(a.command)
        return np.array([state["g"] / 127.5 - 1.0], np.float32)

    return act


def _controllers(model_path: str, calibration: str) -> dict:
    """The touch-only reactive baseline, and with a model the DPM controllers: the paper's
    fixed look-ahead (5 steps), and with a look-ahead calibration (an evaluation run's
    ``calibration.json``) the adaptive and the corrective controller."""
    from pathlib import Path

    from slipkit.pivot.control.catalog import ControllerSpec

    specs = {"reactive": ControllerSpec("reactive")}
    if model_path:
        specs["model_fixed_lookahead"] = ControllerSpec("model_fixed_lookahead", steps=5.0)
    if model_path and calibration:
        from slipkit.pivot.experiments.evaluation import _load_fit

        fit = _load_fit(Path(calibration))
        specs["model_fixed_lookahead"] = ControllerSpec(
            "model_fixed_lookahead", steps=fit.fixed_steps
        )
        specs["model_adaptive_lookahead"] = ControllerSpec("model_adaptive_lookahead", fit=fit)
        specs["model_corrective"] = ControllerSpec("model_corrective", fit=fit)
    return specs


def _summary(rows: list[dict]) -> dict:
    held = [r for r in rows if not r["dropped"]]
    return {
        "within_5_deg": sum(r["error_deg"] <= 5 for r in held) / len(rows),
        "within_10_deg": sum(r["error_deg"] <= 10 for r in held) / len(rows),
        "drops": sum(r["dropped"] for r in rows) / len(rows),
        "mean_return": float(np.mean([r["return"] for r in rows])),
        "median_abs_error_deg": float(np.median([r["error_deg"] for r in rows])),
    }


def main() -> None:
    import stable_baselines3
    import torch
    from stable_baselines3 import PPO

    import slipkit.pivot.env  # noqa: F401

    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--trials", type=int, default=50)
    p.add_argument("--episode-steps", type=int, default=600)
    p.add_argument("--model", default="", help="model.onnx: the DPM controllers too")
    p.add_argument("--calibration", default="", help="an evaluation's calibration.json")
    args = p.parse_args()
    torch.set_num_threads(1)
    make = lambda: gymnasium.make(  # noqa: E731
        "slipkit/Pivot-v0", normalize=True, max_steps=args.episode_steps,
        max_episode_steps=args.episode_steps,
    )  # fmt: skip
    t0 = time.perf_counter()
    model = PPO("MultiInputPolicy", make(), seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=args.steps)
    train_s = time.perf_counter() - t0
    env = make()
    policy = lambda obs, info: model.predict(obs, deterministic=True)[0]  # noqa: E731
    seeds = range(10_000, 10_000 + args.trials)
    ppo = _summary([_run(env, s, policy) for s in seeds])
    from slipkit.pivot.model.runtime import PredictiveModel

    baselines = {}
    for name, spec in _controllers(args.model, args.calibration).items():
        model = PredictiveModel(args.model) if spec.needs_model else None
        act = _controller_policy(env, lambda spec=spec, model=model: spec.build(model))
        baselines[name] = _summary([_run(env, s, act) for s in seeds])
    result = {
        "machine": machine(f"stable-baselines3 {stable_baselines3.__version__}"),
        "train_steps": args.steps,
        "train_wall_s": train_s,
        "episode_steps": args.episode_steps,
        "trials": args.trials,
        "model": args.model,
        "calibration": args.calibration,
        "ppo": ppo,
        **baselines,
    }
    write_result("ppo_pivot", result)
    for name, row in (("ppo", ppo), *baselines.items()):
        print(name, ", ".join(f"{k} {v:.3g}" for k, v in row.items()))


if __name__ == "__main__":
    main()
