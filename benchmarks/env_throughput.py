"""Control steps/s of ``Go2Env`` against a bare ``mujoco.rollout`` over the same models.

Both sides step the same per-env models with the same substeps and thread pool, and the bare
side replays exactly the states and controls the env produced (same contacts, same cost); the ratio
(env / bare) is what the env costs over the physics limit. Target: ratio >= 0.95 at N = 1024.

    python benchmarks/env_throughput.py [--num-envs 1024 4096] [--steps 100] [--out FILE]

With ``--backend warp`` it measures ``Go2Env`` on MuJoCo Warp against ``Go2Env`` on the C
engine at the same N in the same run (ratio warp / cpu), and the Warp env against its bare
backend (ratio env / bare). On Warp's CPU device (single-threaded) use small N:

    python benchmarks/env_throughput.py --backend warp --warp-device cpu --num-envs 4 16 --steps 20
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import argparse
import time

import torch

from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.reports.benchmarks import target, write_record
from embodyrl.robots.go2 import constants as go2


def env_steps_per_s(env: Go2Env, steps: int) -> tuple[float, list]:
    """Random actions through TorchRL's rollout (specs, partial resets and all).

    Also records every physics call (start state, controls) through the backend's
    ``recording()``, so the bare side can replay exactly the same physics.
    """
    env.rollout(5, break_when_any_done=False)
    with env.sim.recording() as calls:
        start = time.perf_counter()
        env.rollout(steps, break_when_any_done=False)
        elapsed = time.perf_counter() - start
    return steps * env.num_envs / elapsed, calls


def bare_steps_per_s(env: Go2Env, calls: list) -> float:
    """``mujoco.rollout`` alone (the backend's ``replay``) over the env's recorded steps."""
    start = time.perf_counter()
    env.sim.replay(calls)
    return len(calls) * env.num_envs / (time.perf_counter() - start)


def warp_bare_steps_per_s(env: Go2Env, steps: int) -> float:
    """The Warp backend alone, holding the home pose (no env work around the physics)."""
    ctrl = torch.tensor(go2.HOME_POSE, device=env.sim.device).expand(env.num_envs, -1)
    env.sim.step(ctrl)
    start = time.perf_counter()
    for _ in range(steps):
        env.sim.step(ctrl)
    if torch.cuda.is_available():
        torch.cuda.synchronize()  # the launches are asynchronous: wait for them
    return steps * env.num_envs / (time.perf_counter() - start)


def compare_warp(num_envs: list[int], steps: int, repeats: int, device: str) -> None:
    """Go2Env on Warp against Go2Env on the C engine, and against its bare backend."""
    print(f"warp device: {device}")
    head = ("N", "cpu env/s", "warp env/s", "warp bare/s", "warp/cpu", "env/bare")
    print(" ".join(f"{h:>{w}}" for h, w in zip(head, (6, 10, 11, 12, 9, 9), strict=True)))
    for n in num_envs:
        cpu = Go2Env(num_envs=n, seed=0)
        warp = Go2Env(num_envs=n, seed=0, cfg=Go2EnvConfig(backend="warp", warp_device=device))
        cpu_best = warp_best = bare_best = 0.0
        for _ in range(repeats):
            cpu_best = max(cpu_best, env_steps_per_s(cpu, steps)[0])
            warp.rollout(2, break_when_any_done=False)
            start = time.perf_counter()
            warp.rollout(steps, break_when_any_done=False)
            warp_best = max(warp_best, steps * n / (time.perf_counter() - start))
            bare_best = max(bare_best, warp_bare_steps_per_s(warp, steps))
        print(
            f"{n:>6} {cpu_best:>10.0f} {warp_best:>11.0f} {bare_best:>12.0f} "
            f"{warp_best / cpu_best:>9.2f} {warp_best / bare_best:>9.2f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, nargs="+", default=None)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--backend", choices=["mujoco_cpu", "warp"], default="mujoco_cpu")
    parser.add_argument("--warp-device", default="cuda", help="cpu | cuda | cuda:K")
    parser.add_argument("--out", default=None, help="also write the result file here (C engine)")
    args = parser.parse_args()
    torch.set_num_threads(1)  # the physics threads own the cores; torch ops here are tiny
    if args.backend == "warp":
        small = args.warp_device == "cpu"  # Warp's CPU device is single-threaded
        default = [4, 16] if small else [1024, 4096, 16384]
        compare_warp(args.num_envs or default, args.steps, args.repeats, args.warp_device)
        return
    args.num_envs = args.num_envs or [1024, 4096]
    print(f"{'N':>6} {'env steps/s':>12} {'bare steps/s':>13} {'ratio':>6}")
    rows = []
    for n in args.num_envs:
        env = Go2Env(num_envs=n, seed=0)
        # Interleave the two so both see the same machine noise; keep the best of each.
        env_best = bare_best = 0.0
        for _ in range(args.repeats):
            env_rate, calls = env_steps_per_s(env, args.steps)
            env_best = max(env_best, env_rate)
            bare_best = max(bare_best, bare_steps_per_s(env, calls))
        print(f"{n:>6} {env_best:>12.0f} {bare_best:>13.0f} {env_best / bare_best:>6.2f}")
        rows.append({"N": n, "env steps/s": env_best, "bare steps/s": bare_best,
                     "env / bare": env_best / bare_best})  # fmt: skip
    if args.out:
        checks = [target(f"env / bare >= 0.95 at N = {r['N']}", r["env / bare"],
                         r["env / bare"] >= 0.95) for r in rows]  # fmt: skip
        print(f"wrote {write_record(args.out, rows, checks)}")


if __name__ == "__main__":
    main()
