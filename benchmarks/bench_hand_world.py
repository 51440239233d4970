"""Speed of the hand world (paper 001): real-time factor, physics and observation costs.

Runs full hold episodes (close until touch, squeeze 0.3 rad, replay the 4.2 s lift-hold-
carry movement at roll 45 deg) of the default cylinder, and of a deformable one (reduced
model, 80 kPa), on one core, at the world's default step (1 ms physics, 250 Hz control and
sensing: 4 physics steps per control step), every sensor on. Prints a table and writes
benchmarks/results/hand_world.json.

The machine may be shared: besides the wall-clock real-time factor (median over the
episodes) it reports the process-CPU-time one and the load average while it ran, and the
costs of ``mj_step`` and of one observation as the 10th percentile of repeated timings
(the least disturbed). ``--instructions`` also counts the machine instructions of one
episode of each (``valgrind --tool=callgrind``: the difference of a run of 1 + 3 episodes
and one of 1 + 1, halved; repeatable under any load, it takes a few minutes).

Usage: python benchmarks/bench_hand_world.py [--episodes N] [--instructions]
       python benchmarks/bench_hand_world.py --only-episodes {rigid,deformable} K
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from _common import callgrind_instructions, machine, write_result  # noqa: E402
from slipkit.core.control import Done, Fault  # noqa: E402
from slipkit.hand.control.touch import TouchCloser  # noqa: E402
from slipkit.hand.interface import GRASP_FINGERS, HandCommand  # noqa: E402
from slipkit.hand.movement import lift_hold_carry  # noqa: E402
from slipkit.hand.objects import HandObjectSpec, HandPartSpec  # noqa: E402
from slipkit.hand.world import HandWorld  # noqa: E402

SOFT = HandObjectSpec(name="soft-can", youngs_modulus_kpa=80.0, mass_kg=0.1)
#: issue 13's new shapes: a bundled mesh (MuJoCo's convex-hull collisions) and a compound
MESH = HandObjectSpec(name="egg", shape="mesh", mesh_file="egg.obj", grasp_depth_mm=32)
COMPOUND = HandObjectSpec(
    name="l-bracket",
    shape="compound",
    grasp_depth_mm=30,
    parts=(
        HandPartSpec("box", (40.0, 40.0, 50.0), (0.0, 0.0, 0.0)),
        HandPartSpec("box", (40.0, 60.0, 30.0), (0.0, -10.0, 40.0)),
    ),
)


def episode(world: HandWorld, seed: int, obj=None) -> tuple[float, float, int]:
    """One hold episode: (wall s, process CPU s, control steps)."""
    kw = {} if obj is None else {"object": obj}
    obs = world.reset(seed=seed, movement=lift_hold_carry(45.0), **kw)
    closer = TouchCloser()
    t0, c0 = time.perf_counter(), time.process_time()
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
    return time.perf_counter() - t0, time.process_time() - c0, steps


def _quantile(fn, n: int = 100, reps: int = 40, q: float = 0.1) -> float:
    """The ``q`` quantile of ``reps`` timings of ``n`` calls (s per call)."""
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t) / n)
    return float(np.quantile(times, q))


def measure(obj, episodes: int) -> dict:
    world = HandWorld()
    episode(world, 0, obj)  # warm-up (compiles the model)
    runs = [episode(world, s, obj) for s in range(1, episodes + 1)]
    dt = world.control_dt_s
    wall = statistics.median(w / n for w, _, n in runs)
    cpu = statistics.median(c / n for _, c, n in runs)
    n_sub = round(dt / world.model.opt.timestep)
    m, d = world.model, world.data
    step_s = _quantile(lambda: mujoco.mj_step(m, d))
    obs_s = _quantile(world._observe)
    control_s = _quantile(world.step)
    return {
        "real_time_factor": dt / wall,
        "real_time_factor_cpu_time": dt / cpu,
        "real_time_factor_least_disturbed": dt / control_s,
        "control_step_us": wall * 1e6,
        "control_step_us_least_disturbed": control_s * 1e6,
        "mj_step_us": step_s * 1e6,
        "observation_us": obs_s * 1e6,
        "python_per_physics_step_us": (control_s - n_sub * step_s) / n_sub * 1e6,
        "n_contacts_last": int(d.ncon),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--instructions", action="store_true")
    parser.add_argument("--only-episodes", nargs=2, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.only_episodes is not None:  # under callgrind: warm-up + K episodes, no output
        kind, k = args.only_episodes
        world, obj = HandWorld(), SOFT if kind == "deformable" else None
        for s in range(int(k) + 1):
            episode(world, s, obj)
        return
    rigid = measure(None, args.episodes)
    soft = measure(SOFT, args.episodes)
    shapes = {
        name: measure(obj, args.episodes) for name, obj in (("mesh", MESH), ("compound", COMPOUND))
    }
    result = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(f"mujoco {mujoco.__version__}"),
        "load_average_1min": os.getloadavg()[0],
        **rigid,
        **{f"deformable_{k}": v for k, v in soft.items()},
        **{f"{name}_real_time_factor": v["real_time_factor"] for name, v in shapes.items()},
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    if args.instructions:
        for kind in ("rigid", "deformable"):
            counted = callgrind_instructions(__file__, ["--only-episodes", kind], (1, 3))
            result[f"{kind}_instructions_per_episode_m"] = counted["instructions"] / 1e6
            result[f"{kind}_mj_step_share_of_instructions"] = counted["mj_step_share"]
    assert np.isfinite(result["real_time_factor"])
    write_result("hand_world", result, width=44)


if __name__ == "__main__":
    main()
