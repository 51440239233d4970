"""Hardware-in-the-loop timing: full pivot trials driver -> Modbus -> emulator -> MuJoCo.

For Modbus TCP (loopback, through the emulator's cable proxy) and Modbus RTU (115200 baud
on a pty pair), runs ``--trials`` trials of the reactive controller at the 10 ms period and
measures each period (wake to wake), its p99 jitter (|period - 10 ms|), the share of
overruns (periods longer than 11 ms) and the command round trip (request written + status
read back, per period), with the median time of each part of a period (the emulator's world
step, the status read, the command write, the tactile frame read). Then times the bare Modbus exchange (one go-to write + one status
read, no world) ``--exchanges`` times per transport. Writes benchmarks/results/hil.json.
"""

from __future__ import annotations

import argparse
import datetime
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from _common import machine, write_result  # noqa: E402


def _trials(transport: str, n: int) -> dict:
    from slipkit.pivot.control.baselines import ReactiveClose
    from slipkit.pivot.experiments.episode import START_DEG, EndRules, TrialSpec, run_episode
    from slipkit.pivot.hardware.emulator import EmulatedRig, emulated_backend
    from slipkit.pivot.world import PivotWorldConfig

    cfg = PivotWorldConfig()
    periods, round_trips = [], []
    parts: dict[str, list[float]] = {}
    for seed in range(n):
        rig = EmulatedRig(cfg, transport)
        backend = emulated_backend(rig)
        _timed(rig, "tick", "world_step", parts)
        backend.clock.on_tick = rig.tick
        _timed(backend.gripper, "status", "status_read", parts)
        _timed(backend.gripper, "command", "command_write", parts)
        _timed(backend.tactile, "read", "tactile_read", parts)
        spec = TrialSpec(seed, cfg.object, "hil", 90.0, 1.5, cfg.gripper.command_latency_s,
                         cfg.sensing_delay_steps, START_DEG)  # fmt: skip
        try:
            run_episode(backend, ReactiveClose(), spec, EndRules())
        finally:
            backend.close()
            rig.close()
        periods += backend.timing.periods_s[1:]  # the first period starts at the reset
        round_trips += backend.timing.round_trip_s
    p, rt = np.array(periods) * 1e3, np.array(round_trips) * 1e3
    return {
        "periods": int(len(p)),
        "period_median_ms": float(np.median(p)),
        "jitter_p99_ms": float(np.percentile(np.abs(p - 10.0), 99)),
        "overrun_share": float(np.mean(p > 11.0)),
        "round_trip_median_ms": float(np.median(rt)),
        "round_trip_p99_ms": float(np.percentile(rt, 99)),
        **{f"{k}_median_ms": float(np.median(v)) * 1e3 for k, v in parts.items()},
    }


def _timed(obj, method: str, key: str, into: dict) -> None:
    """Time every call of ``obj.method`` into ``into[key]`` (s)."""
    fn = getattr(obj, method)

    def timed(*args, **kwargs):
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        into.setdefault(key, []).append(time.perf_counter() - t)
        return out

    setattr(obj, method, timed)


def _exchanges(transport: str, n: int) -> dict:
    from slipkit.pivot.hardware.emulator import EmulatedRig, emulated_backend

    rig = EmulatedRig(None, transport)
    backend = emulated_backend(rig)
    gripper = backend.gripper
    gripper.activate()
    out = np.empty(n)
    for i in range(n):
        t = time.perf_counter()
        gripper.command(100 + i % 50, 255, 255)
        gripper.status()
        out[i] = time.perf_counter() - t
    backend.close()
    rig.close()
    out *= 1e3
    return {"median_ms": float(np.median(out)), "p99_ms": float(np.percentile(out, 99))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=3)
    p.add_argument("--exchanges", type=int, default=500)
    args = p.parse_args()
    import mujoco
    import pymodbus

    result: dict = {
        "date": datetime.date.today().isoformat(),
        "machine": machine(f"mujoco {mujoco.__version__}", f"pymodbus {pymodbus.__version__}"),
        "load_1min": os.getloadavg()[0],
    }
    for transport in ("tcp", "rtu"):
        result[f"{transport}_trials"] = _trials(transport, args.trials)
        result[f"{transport}_exchange"] = _exchanges(transport, args.exchanges)
    write_result("hil", result)
    for key, value in result.items():
        if isinstance(value, dict):
            print(key, {k: round(v, 3) for k, v in value.items()})


if __name__ == "__main__":
    main()
