"""Speed of the pivot world: physics steps/s, real-time factor, cost of one observation.

Runs full 3 s episodes (0.3 s hold, slip at 1.5 N, re-close at 120 deg, rest) with
tactile rendering on at 100 Hz, on one core. Prints a table and writes
benchmarks/results/pivot_world.json. Usage: python benchmarks/bench_pivot_world.py
"""

from __future__ import annotations

import os
import resource
import statistics
import time
import timeit

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco  # noqa: E402

from _common import machine, write_result  # noqa: E402
from slipkit.pivot.interface import PivotCommand  # noqa: E402
from slipkit.pivot.world import PivotWorld  # noqa: E402


def episode(world: PivotWorld, seed: int) -> tuple[float, int]:
    world.reset(seed=seed, ee_angle_deg=10.0)
    hold = world.closing_for_force(world.config.hold_force_n)
    t0 = time.perf_counter()
    closed = False
    for i in range(300):
        cmd = None
        if i == 30:
            cmd = PivotCommand(grip_position=world.closing_for_force(1.5))
        elif not closed and i > 30 and world.ground_truth().angle_deg > 120.0:
            cmd, closed = PivotCommand(grip_position=hold), True
        world.step(cmd)
    return time.perf_counter() - t0, 300


def main() -> None:
    world = PivotWorld()
    episode(world, 0)  # warm-up (compile, caches)
    walls = [episode(world, s)[0] for s in range(1, 11)]
    frame_s = statistics.median(walls) / 300
    n_sub = round(world.control_dt_s / world.model.opt.timestep)
    # the observation alone (tactile images, dynamic channel, IMU, truth), no physics
    n = 2000
    obs_s = timeit.timeit(world._observe, number=n) / n
    m, d = world.model, world.data
    step_s = timeit.timeit(lambda: mujoco.mj_step(m, d), number=n) / n
    result = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(f"mujoco {mujoco.__version__}"),
        "episode_s_simulated": 3.0,
        "episode_wall_s_median": statistics.median(walls),
        "real_time_factor": 0.01 / frame_s,
        "control_step_us": frame_s * 1e6,
        "physics_steps_per_s": n_sub / frame_s,
        "mj_step_with_tactile_us": step_s * 1e6,
        "observation_us": obs_s * 1e6,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    write_result("pivot_world", result, width=28)


if __name__ == "__main__":
    main()
