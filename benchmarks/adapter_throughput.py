"""Adaptation throughput, as ratios measured in one run (the machine is shared and noisy).

1. Adapter training samples/s per temporal encoder (windows cut from an on-disk dataset,
   forward + backward + Adam), and each against the LSTM's.
2. Dataset collection steps/s (base policy in the loop, history features, truth labels,
   writing to disk) against a plain env rollout with random actions on the same envs.
3. The adaptive policy's step cost (history -> adapter -> frozen URMA) against the oracle
   policy's at batch 1024.

python benchmarks/adapter_throughput.py [--num-envs 144 --steps 200 --batch 1024 --repeats 3]
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import argparse
import tempfile
import time
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl.adaptation import HistoryWindow
from embodyrl.data import CollectConfig, Collection, EmbodimentDataset
from embodyrl.data.targets import normalised_loss
from embodyrl.modules.adapters import ENCODERS, AdapterConfig, make_adapter
from embodyrl.modules.adaptive_policy import make_adaptive_policy
from embodyrl.modules.loading import load_policy
from embodyrl.tasks.factory import make_env

POLICY = "artifacts/base_policy/policy.pt"


def best_of(fn, repeats: int) -> float:
    """Fastest wall-clock of ``repeats`` calls (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def collection(args, root: Path) -> tuple[float, float]:
    """(collection steps/s, plain rollout steps/s) on ``num_envs`` envs x ``steps``."""
    cfg = CollectConfig(out_dir=str(root), base_policy=POLICY, trajectories=args.num_envs,
                        steps=args.steps, num_envs=args.num_envs, threads=args.threads)  # fmt: skip
    collect = Collection(cfg)
    env = make_env(args.num_envs, 0, collect.env_cfg, {"terms": collect.terms},
                   nthread=args.threads)  # fmt: skip
    steps = args.num_envs * args.steps
    plain, coll = [], []
    for _ in range(args.repeats):  # interleaved, so both see the same load
        plain.append(best_of(lambda: env.rollout(args.steps, break_when_any_done=False), 1))
        coll.append(best_of(lambda: collect.storage.write(
            range(args.num_envs), collect.collect_chunk(range(args.num_envs))), 1))  # fmt: skip
    collect.write_card(0.0)
    return steps / min(coll), steps / min(plain)


def training(args, root: Path) -> dict[str, float]:
    """Adapter training samples/s per encoder (CPU defaults, window 20)."""
    data = EmbodimentDataset(root, "train")
    gen = torch.Generator().manual_seed(0)
    out = {}
    for encoder in ENCODERS:
        net = make_adapter(AdapterConfig(encoder=encoder, latent_dim=data.latent_dim)).module
        opt = torch.optim.Adam(net.parameters(), lr=1e-3)

        def step(net=net, opt=opt):
            loss = normalised_loss(net, data.sample(args.train_batch, 20, gen))
            opt.zero_grad()
            loss.backward()
            opt.step()

        step()  # warm-up
        out[encoder] = args.train_batch / best_of(step, args.repeats)
    return out


def policy_cost(args) -> dict[str, float]:
    """Adaptive-policy forward time / oracle forward time at batch ``args.batch``."""
    policy, _ = load_policy(POLICY)
    env = make_env(args.batch, 0, None, {"terms": {}}, nthread=args.threads)
    env.append_transform(HistoryWindow(20))
    td = env.rollout(3, break_when_any_done=False)[:, -1]
    ratios = {}
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        oracle = best_of(lambda: policy(td.clone()), args.repeats)
        for rep in ("explicit", "latent"):
            actor = make_adaptive_policy(
                policy, make_adapter(AdapterConfig(representation=rep, latent_dim=32))
            )
            ratios[rep] = best_of(lambda a=actor: a(td.clone()), args.repeats) / oracle
    ratios["oracle_ms"] = 1000 * oracle
    return ratios


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--num-envs", type=int, default=144)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--batch", type=int, default=1024, help="policy batch")
    p.add_argument("--train-batch", type=int, default=128)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=None, help="MuJoCo threads")
    p.add_argument("--torch-threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.torch_threads)
    with tempfile.TemporaryDirectory() as tmp:
        coll, plain = collection(args, Path(tmp))
        print(f"collection: {coll:,.0f} steps/s vs plain env rollout {plain:,.0f} steps/s "
              f"-> ratio {coll / plain:.2f}")  # fmt: skip
        train = training(args, Path(tmp))
        for encoder, rate in train.items():
            print(f"adapter training ({encoder}): {rate:,.0f} samples/s "
                  f"-> {rate / train['lstm']:.2f} x lstm")  # fmt: skip
    cost = policy_cost(args)
    print(f"oracle policy step at batch {args.batch}: {cost['oracle_ms']:.1f} ms")
    for rep in ("explicit", "latent"):
        print(f"adaptive policy ({rep}) step cost: {cost[rep]:.2f} x oracle")


if __name__ == "__main__":
    main()
