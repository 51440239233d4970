"""Speed of the pivot world: physics steps/s, real-time factor, cost of one observation.

Runs full 3 s episodes (0.3 s hold, slip at 1.5 N, re-close at 120 deg, rest) with
tactile rendering on at 100 Hz, on one core. Prints a table and writes
benchmarks/results/pivot_world.json.

The machine may be shared: besides the wall-clock real-time factor (median over the
episodes) it reports the process-CPU-time one (median and best episode) and the load
average while it ran. ``--instructions`` also counts the machine instructions of one
episode with ``valgrind --tool=callgrind`` (repeatable under any load: the difference of a
run of 1 + 3 episodes and one of 1 + 1, halved; it takes a few minutes).

Usage: python benchmarks/bench_pivot_world.py [--episodes N] [--instructions]
       python benchmarks/bench_pivot_world.py --only-episodes K   (what callgrind runs)
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
import timeit

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco  # noqa: E402

from _common import callgrind_instructions, machine, write_result  # noqa: E402
from slipkit.pivot.interface import PivotCommand  # noqa: E402
from slipkit.pivot.world import PivotWorld  # noqa: E402

STEPS = 300  # control steps per episode (3 s)


def episode(world: PivotWorld, seed: int) -> tuple[float, float]:
    """One episode: (wall s, process CPU s)."""
    world.reset(seed=seed, ee_angle_deg=10.0)
    hold = world.closing_for_force(world.config.hold_force_n)
    t0, c0 = time.perf_counter(), time.process_time()
    closed = False
    for i in range(STEPS):
        cmd = None
        if i == 30:
            cmd = PivotCommand(grip_position=world.closing_for_force(1.5))
        elif not closed and i > 30 and world.ground_truth().angle_deg > 120.0:
            cmd, closed = PivotCommand(grip_position=hold), True
        world.step(cmd)
    return time.perf_counter() - t0, time.process_time() - c0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--instructions", action="store_true")
    parser.add_argument("--only-episodes", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    world = PivotWorld()
    if args.only_episodes is not None:  # under callgrind: warm-up + K episodes, no output
        for s in range(args.only_episodes + 1):
            episode(world, s)
        return
    episode(world, 0)  # warm-up (compile, caches)
    load = os.getloadavg()[0]
    runs = [episode(world, s) for s in range(1, args.episodes + 1)]
    walls, cpus = [w for w, _ in runs], [c for _, c in runs]
    frame_s = statistics.median(walls) / STEPS
    cpu_frame_s = statistics.median(cpus) / STEPS
    n_sub = round(world.control_dt_s / world.model.opt.timestep)
    # the observation alone (tactile images, dynamic channel, IMU, truth), no physics
    n = 2000
    obs_s = timeit.timeit(world._observe, number=n) / n
    m, d = world.model, world.data
    step_s = timeit.timeit(lambda: mujoco.mj_step(m, d), number=n) / n
    result = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(f"mujoco {mujoco.__version__}"),
        "load_average_1min": (load + os.getloadavg()[0]) / 2,
        "episode_s_simulated": STEPS * world.control_dt_s,
        "episode_wall_s_median": statistics.median(walls),
        "real_time_factor": world.control_dt_s / frame_s,
        "real_time_factor_cpu_time": world.control_dt_s / cpu_frame_s,
        "real_time_factor_cpu_time_best": world.control_dt_s * STEPS / min(cpus),
        "control_step_us": frame_s * 1e6,
        "control_step_cpu_us": cpu_frame_s * 1e6,
        "physics_steps_per_s": n_sub / frame_s,
        "mj_step_with_tactile_us": step_s * 1e6,
        "observation_us": obs_s * 1e6,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if args.instructions:
        counted = callgrind_instructions(__file__, ["--only-episodes"], (1, 3))
        result["instructions_per_episode_m"] = counted["instructions"] / 1e6
        result["instructions_per_control_step_k"] = counted["instructions"] / STEPS / 1e3
        result["mj_step_share_of_instructions"] = counted["mj_step_share"]
    write_result("pivot_world", result, width=34)


if __name__ == "__main__":
    main()
