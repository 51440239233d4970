"""PPO (stable-baselines3) trained on slipkit/Pivot-v0, evaluated against the reactive baseline.

Trains PPO with default hyper-parameters (normalised observations and actions, random targets
30..170 deg, episodes capped at ``--episode-steps``) for ``--steps`` environment steps, then
runs the deterministic policy and the reactive baseline (the evaluation's touch-only
controller) on the same ``--trials`` seeded episodes and reports the share of episodes that
end at rest within +-5 / +-10 deg, drops and the mean return. Writes
benchmarks/results/ppo_pivot.json (numbers for BENCHMARKS.md, next to the DPM controllers).

    .venv/bin/python benchmarks/bench_ppo.py [--steps 200000] [--trials 50]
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


def _reactive(env):
    from slipkit.pivot.control.baselines import ReactiveClose
    from slipkit.pivot.experiments.episode import touch_opening

    u = env.unwrapped
    state = {}

    def act(obs, info):
        if u.steps == 0:
            state["ctrl"] = ReactiveClose()
            opening = touch_opening(u.observation, u.world.config, 2.1)
            state["ctrl"].reset(u.target, initial_deg=10.0, open_position=opening)
            state["g"] = float(u.world.closing_for_force(u.world.config.hold_force_n))
        a = state["ctrl"].step(u.observation)
        if a.command is not None:
            state["g"] = float(a.command)
        return np.array([state["g"] / 127.5 - 1.0], np.float32)

    return act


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
    reactive = _summary([_run(env, s, _reactive(env)) for s in seeds])
    result = {
        "machine": machine(f"stable-baselines3 {stable_baselines3.__version__}"),
        "train_steps": args.steps,
        "train_wall_s": train_s,
        "episode_steps": args.episode_steps,
        "trials": args.trials,
        "ppo": ppo,
        "reactive": reactive,
    }
    write_result("ppo_pivot", result)
    for name, row in (("ppo", ppo), ("reactive", reactive)):
        print(name, ", ".join(f"{k} {v:.3g}" for k, v in row.items()))


if __name__ == "__main__":
    main()
