"""Speed of the hand world (paper 001): real-time factor, physics and observation costs.

Runs full hold episodes (close until touch, squeeze 0.3 rad, replay the 4.2 s lift-hold-
carry movement) of the default cylinder, and of a deformable one (reduced model, 80 kPa),
on one core, at 1 ms physics steps and a 250 Hz
control rate (4 physics steps per control step). Prints a table and writes
benchmarks/results/hand_world.json. Usage: python benchmarks/bench_hand_world.py
"""

from __future__ import annotations

import os
import resource
import statistics
import time
import timeit

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from _common import machine, write_result  # noqa: E402
from slipkit.core.control import Done, Fault  # noqa: E402
from slipkit.hand.control.touch import TouchCloser  # noqa: E402
from slipkit.hand.interface import GRASP_FINGERS, HandCommand  # noqa: E402
from slipkit.hand.movement import lift_hold_carry  # noqa: E402
from slipkit.hand.objects import HandObjectSpec  # noqa: E402
from slipkit.hand.world import HandWorld  # noqa: E402


def episode(world: HandWorld, seed: int, obj=None) -> tuple[float, int]:
    kw = {} if obj is None else {"object": obj}
    obs = world.reset(seed=seed, movement=lift_hold_carry(45.0), **kw)
    closer = TouchCloser()
    t0 = time.perf_counter()
    steps = 0
    while True:
        action = closer.step(obs)
        obs = world.step(action.command)
        steps += 1
        if action.has(Done) or action.has(Fault):
            break
    targets = np.array(action.command.motor_position_rad)
    targets[list(GRASP_FINGERS)] += 0.3
    world.step(HandCommand(motor_position_rad=tuple(targets), play_movement=True))
    steps += 1
    for _ in range(int(4.2 / world.control_dt_s)):
        world.step()
        steps += 1
    return time.perf_counter() - t0, steps


def main() -> None:
    world = HandWorld()
    episode(world, 0)  # warm-up
    runs = [episode(world, s) for s in range(1, 9)]
    frame_s = statistics.median(w / n for w, n in runs)
    n_sub = round(world.control_dt_s / world.model.opt.timestep)
    n = 2000
    obs_s = timeit.timeit(world._observe, number=n) / n
    m, d = world.model, world.data
    step_s = timeit.timeit(lambda: mujoco.mj_step(m, d), number=n) / n
    soft = HandObjectSpec(name="soft-can", youngs_modulus_kpa=80.0, mass_kg=0.1)
    soft_world = HandWorld()
    episode(soft_world, 0, soft)
    soft_runs = [episode(soft_world, s, soft) for s in range(1, 9)]
    soft_frame_s = statistics.median(w / n for w, n in soft_runs)
    result = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(f"mujoco {mujoco.__version__}"),
        "episode_wall_s_median": statistics.median(w for w, _ in runs),
        "real_time_factor": world.control_dt_s / frame_s,
        "real_time_factor_deformable_cylinder": world.control_dt_s / soft_frame_s,
        "control_step_us": frame_s * 1e6,
        "physics_steps_per_s": n_sub / frame_s,
        "mj_step_us": step_s * 1e6,
        "observation_us": obs_s * 1e6,
        "python_overhead_per_physics_step_us": (frame_s - obs_s) / n_sub * 1e6 - step_s * 1e6,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "n_contacts_last": int(d.ncon),
    }
    assert np.isfinite(result["real_time_factor"])
    write_result("hand_world", result, width=36)


if __name__ == "__main__":
    main()
