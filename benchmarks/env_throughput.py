"""Control steps/s of ``Go2Env`` against a bare ``mujoco.rollout`` over the same models.

Both sides step the same per-env models with the same substeps and thread pool, and the bare
side replays exactly the states and controls the env produced (same contacts, same cost); the ratio
(env / bare) is what the env costs over the physics limit. Target: ratio >= 0.7 at N = 1024.

    python benchmarks/env_throughput.py [--num-envs 1024 4096] [--steps 100]
"""

from __future__ import annotations

import argparse
import time

import torch

from embodyrl.envs import Go2Env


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, nargs="+", default=[1024, 4096])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)  # the physics threads own the cores; torch ops here are tiny
    print(f"{'N':>6} {'env steps/s':>12} {'bare steps/s':>13} {'ratio':>6}")
    for n in args.num_envs:
        env = Go2Env(num_envs=n, seed=0)
        # Interleave the two so both see the same machine noise; keep the best of each.
        env_best = bare_best = 0.0
        for _ in range(args.repeats):
            env_rate, calls = env_steps_per_s(env, args.steps)
            env_best = max(env_best, env_rate)
            bare_best = max(bare_best, bare_steps_per_s(env, calls))
        print(f"{n:>6} {env_best:>12.0f} {bare_best:>13.0f} {env_best / bare_best:>6.2f}")


if __name__ == "__main__":
    main()
