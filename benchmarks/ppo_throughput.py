"""PPO throughput: env-only frames/s, end-to-end PPO frames/s (collect + learn), their ratio,
and the learner step time with and without bfloat16 autocast, all measured in one run.

    python benchmarks/ppo_throughput.py [--iterations 3] [--out FILE] [overrides ...]

Overrides use the recipe's Hydra syntax (e.g. ``num_envs=512 ppo.epochs=3``), so the numbers
describe exactly the configuration the recipe trains with; the default is ``preset=nominal``,
what ``make train`` runs (``preset=smoke`` etc. replace it). Target: ratio >= 0.5.

``--backend warp`` measures the same configuration on MuJoCo Warp and on the C engine in one
run and adds the ratios warp / cpu (on Warp's CPU device only at small ``num_envs``):

    python benchmarks/ppo_throughput.py --backend warp --warp-device cpu num_envs=8 steps_per_env=8
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import argparse
import tempfile
import time
from dataclasses import dataclass

import torch

from embodyrl.reports.benchmarks import target, write_record
from embodyrl.training.pipeline import hydra_compose
from embodyrl.training.ppo import PPOTrainer


def env_only_fps(trainer: PPOTrainer, steps: int) -> float:
    """Random actions through the same transformed env, no policy, no learning."""
    env = trainer.env
    env.rollout(2, break_when_any_done=False)
    start = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)
    return steps * trainer.cfg.num_envs / (time.perf_counter() - start)


def ppo_fps(trainer: PPOTrainer, iterations: int) -> tuple[float, float, float]:
    """(end-to-end frames/s, collect frames/s, learner seconds per iteration)."""
    collector = trainer.collector
    collect_s = learn_s = frames = 0.0
    t0 = time.perf_counter()
    for i, data in enumerate(collector):
        t1 = time.perf_counter()
        trainer._learn(data)
        t2 = time.perf_counter()
        if i > 0:  # the first iteration warms up allocations and the thread pool
            collect_s += t1 - t0
            learn_s += t2 - t1
            frames += data.numel()
        if i == iterations:
            break
        t0 = time.perf_counter()
    collector.shutdown()
    return frames / (collect_s + learn_s), frames / collect_s, learn_s / iterations


def learner_step_s(trainer: PPOTrainer, data, bf16: bool, repeats: int = 3) -> float:
    """Seconds for one PPO update over one batch (all epochs and minibatches)."""
    trainer.bf16_learn = bf16
    trainer._learn(data)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        trainer._learn(data)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--backend", choices=["mujoco_cpu", "warp"], default="mujoco_cpu")
    parser.add_argument("--warp-device", default="cuda", help="cpu | cuda | cuda:K")
    parser.add_argument("--out", default=None, help="also write the result file here")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    overrides = ["preset=nominal", "logging.wandb_mode=disabled", "eval.every=0", *args.overrides]
    if args.backend == "warp":
        warp = [*overrides, "++env.backend=warp", f"++env.warp_device={args.warp_device}"]
        cpu, gpu = measure(overrides, args.iterations), measure(warp, args.iterations)
        print(f"== C engine (mujoco_cpu)\n{cpu.text}")
        print(f"== MuJoCo Warp on {args.warp_device}\n{gpu.text}")
        for name, rate in gpu.rates.items():
            print(f"{name} warp / cpu: {rate / cpu.rates[name]:.2f}")
        return
    result = measure(overrides, args.iterations)
    print(result.text)
    if args.out:
        ratio = result.rates["PPO end-to-end frames/s"] / result.rates["env-only frames/s"]
        rows = [{"rate": name, "frames/s": rate} for name, rate in result.rates.items()]
        check = target("PPO end-to-end / env-only >= 0.5", ratio, ratio >= 0.5)
        note = result.text.splitlines()[0]
        print(f"wrote {write_record(args.out, rows, [check], note)}")


@dataclass
class Measured:
    """The report of one configuration and its rates (frames/s by name)."""

    text: str
    rates: dict[str, float]


def measure(overrides: list[str], iterations: int, bf16: bool = True) -> Measured:
    """Every number of the module docstring for the recipe config with ``overrides``
    (``bf16=False``: without the bfloat16 learner step, slow where the CPU lacks it)."""
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = PPOTrainer(hydra_compose("ppo_urma", overrides), run_dir)
        cfg = trainer.cfg
        env_fps = env_only_fps(trainer, cfg.steps_per_env * 2)
        e2e_fps, collect_fps, learn_s = ppo_fps(trainer, iterations)
        with torch.no_grad():
            batch = trainer.env.rollout(cfg.steps_per_env, trainer.actor, break_when_any_done=False)
        fp32_s = learner_step_s(trainer, batch, bf16=False)
        bf16_s = learner_step_s(trainer, batch, bf16=True) if bf16 else float("nan")
        trainer.logger.close()
    frames = cfg.num_envs * cfg.steps_per_env
    lines = [
        f"config: num_envs={cfg.num_envs} steps_per_env={cfg.steps_per_env} "
        f"epochs={cfg.ppo.epochs} minibatches={cfg.ppo.minibatches} "
        f"threads={torch.get_num_threads()}",
        f"env-only frames/s        {env_fps:10.0f}",
        f"collect frames/s         {collect_fps:10.0f}",
        f"PPO end-to-end frames/s  {e2e_fps:10.0f}",
        f"ratio (PPO / env-only)   {e2e_fps / env_fps:10.2f}",
        f"per iteration: collect {frames / collect_fps:.2f} s, learn {learn_s:.2f} s "
        f"({learn_s / (frames / collect_fps + learn_s):.0%} of the loop)",
        f"learner step ({frames} frames): float32 {fp32_s:.2f} s, bf16 autocast {bf16_s:.2f} s, "
        f"bf16 speed-up {fp32_s / bf16_s:.2f}x",
    ]
    rates = {
        "env-only frames/s": env_fps,
        "collect frames/s": collect_fps,
        "learn frames/s": frames / learn_s,
        "PPO end-to-end frames/s": e2e_fps,
    }
    return Measured("\n".join(lines), rates)


if __name__ == "__main__":
    main()
