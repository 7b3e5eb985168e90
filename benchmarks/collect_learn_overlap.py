"""What asynchronous collection could gain on this machine: collection and the PPO update run
at the same time, each pinned to its own core, against the serial loop on all cores.

    python benchmarks/collect_learn_overlap.py [--iterations 3] [--out FILE] [overrides ...]

Serial: the recipe's loop (collect a batch with every core, then learn on it with every
core). Overlapped: two processes started together, one collecting with one core (MuJoCo and
torch one thread each), one learning on a batch of the same size with the other core; each
is timed while the other runs. An asynchronous collector's iteration can take no less than
the slower of the two, so serial / max(collect, learn) bounds its speed-up from above (it
also pays weight syncing and learns one batch behind the policy that collected it).
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import argparse
import multiprocessing as mp
import os
import tempfile
import time

import torch

from embodyrl.reports.benchmarks import target, write_record
from embodyrl.training.pipeline import hydra_compose


def _trainer(overrides: list[str], run_dir: str):
    from embodyrl.training.ppo import PPOTrainer

    return PPOTrainer(hydra_compose("ppo_urma", overrides), run_dir)


def _pin(core: int) -> None:
    """This process on ``core`` alone: torch and MuJoCo one thread each."""
    os.sched_setaffinity(0, {core})
    os.cpu_count = lambda: 1  # MuJoCo's thread pool is sized from it (sim/mujoco_cpu.py)
    torch.set_num_threads(1)


def _collect_seconds(trainer, iterations: int) -> float:
    """Seconds per batch of the trainer's collector (after one warm-up batch)."""
    times, t0 = [], time.perf_counter()
    for i, _ in enumerate(trainer.collector):
        t1 = time.perf_counter()
        if i > 0:
            times.append(t1 - t0)
        if i == iterations:
            break
        t0 = time.perf_counter()
    trainer.collector.shutdown()
    return sum(times) / len(times)


def _batch(trainer):
    """One batch of the collector's size, from the trainer's policy."""
    with torch.no_grad():
        return trainer.env.rollout(
            trainer.cfg.steps_per_env, trainer.actor, break_when_any_done=False
        )


def _learn_seconds(trainer, batch, iterations: int) -> float:
    """Seconds per PPO update on ``batch`` (after one warm-up update)."""
    trainer._learn(batch)
    start = time.perf_counter()
    for _ in range(iterations):
        trainer._learn(batch)
    return (time.perf_counter() - start) / iterations


def _worker(role: str, core: int, overrides, iterations, ready, go, out) -> None:
    _pin(core)
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = _trainer(overrides, run_dir)
        batch = _batch(trainer) if role == "learn" else None
        ready.wait()  # both built before either starts timing
        go.wait()
        if role == "collect":
            out.put((role, _collect_seconds(trainer, iterations)))
        else:
            out.put((role, _learn_seconds(trainer, batch, iterations)))
        trainer.logger.close()


def overlapped(overrides: list[str], iterations: int) -> dict[str, float]:
    """Seconds per batch of collection and of learning, each on one core, run together."""
    ctx = mp.get_context("spawn")
    ready, go, out = ctx.Barrier(3), ctx.Barrier(3), ctx.Queue()
    procs = [
        ctx.Process(target=_worker, args=(role, core, overrides, iterations, ready, go, out))
        for role, core in (("collect", 0), ("learn", 1))
    ]
    for p in procs:
        p.start()
    ready.wait()
    go.wait()
    result = dict(out.get() for _ in procs)
    for p in procs:
        p.join()
    return result


def serial(overrides: list[str], iterations: int) -> dict[str, float]:
    """Seconds per batch of collection and of learning, one after the other on all cores."""
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = _trainer(overrides, run_dir)
        learn = _learn_seconds(trainer, _batch(trainer), iterations)
        collect = _collect_seconds(trainer, iterations)
        trainer.logger.close()
    return {"collect": collect, "learn": learn}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--out", default=None, help="also write the result file here")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    if len(os.sched_getaffinity(0)) < 2:
        raise SystemExit("needs 2 cores: one collects while the other learns")
    overrides = ["preset=nominal", "logging.wandb_mode=disabled", "eval.every=0", *args.overrides]
    both = overlapped(overrides, args.iterations)
    alone = serial(overrides, args.iterations)
    serial_s, overlap_s = alone["collect"] + alone["learn"], max(both.values())
    rows = [
        {"loop": "serial, all cores", "collect s": alone["collect"], "learn s": alone["learn"],
         "iteration s": serial_s},
        {"loop": "overlapped, a core each", "collect s": both["collect"], "learn s": both["learn"],
         "iteration s": overlap_s},
    ]  # fmt: skip
    for r in rows:
        print(f"{r['loop']:>24}: collect {r['collect s']:.2f} s, learn {r['learn s']:.2f} s, "
              f"iteration {r['iteration s']:.2f} s")  # fmt: skip
    bound = serial_s / overlap_s
    print(f"upper bound of an asynchronous collector's speed-up: {bound:.2f}x")
    if args.out:
        note = f"load average {os.getloadavg()[0]:.2f}; {args.iterations} batches each"
        check = target("async collection bound > 1.1x (worth building)", bound, bound > 1.1)
        print(f"wrote {write_record(args.out, rows, [check], note)}")


if __name__ == "__main__":
    main()
