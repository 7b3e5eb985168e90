"""PPO throughput under OpenMP's two wait policies, in one run: torch's threads spinning
between parallel regions (``ACTIVE``, libgomp's default) against sleeping (``PASSIVE``, what
``import embodyrl`` sets: ``embodyrl/omp.py``).

    python benchmarks/omp_wait_policy.py [--rounds 2] [--iterations 3] [--out FILE] [overrides ...]

libgomp reads the policy once, at load, so each measurement is a fresh process running
``benchmarks/ppo_throughput.py``'s ``measure`` (recipe defaults, ``preset=nominal``); the two
policies alternate, round after round, so a change of the machine's load hits both. Prints
each rate's best per policy and the ratio PASSIVE / ACTIVE (above 1: sleeping is faster).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from embodyrl.reports.benchmarks import write_record

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ("ACTIVE", "PASSIVE")
MEASURE = (
    "import json, sys; from benchmarks.ppo_throughput import measure; "
    "print('RATES', json.dumps(measure(sys.argv[2:], int(sys.argv[1]), bf16=False).rates))"
)


def rates_under(policy: str, iterations: int, overrides: list[str]) -> dict[str, float]:
    """One fresh process's rates with ``OMP_WAIT_POLICY=policy``."""
    env = {**os.environ, "OMP_WAIT_POLICY": policy, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", MEASURE, str(iterations), *overrides],
        cwd=ROOT, env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip
    line = next((x for x in out.stdout.splitlines() if x.startswith("RATES ")), None)
    if out.returncode or line is None:
        raise RuntimeError(f"measuring under {policy} failed:\n{out.stderr[-2000:]}")
    return json.loads(line.removeprefix("RATES "))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--out", default=None, help="also write the result file here")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    overrides = ["preset=nominal", "logging.wandb_mode=disabled", "eval.every=0", *args.overrides]
    best: dict[str, dict[str, float]] = {p: {} for p in POLICIES}
    for r in range(args.rounds):
        for policy in POLICIES:
            for name, rate in rates_under(policy, args.iterations, overrides).items():
                best[policy][name] = max(best[policy].get(name, 0.0), rate)
            print(f"round {r + 1}: {policy} done", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f}; {args.rounds} rounds; best of each")
    print(f"{'rate':>24} {'ACTIVE':>9} {'PASSIVE':>9} {'PASSIVE/ACTIVE':>15}")
    rows = []
    for name, active in best["ACTIVE"].items():
        passive = best["PASSIVE"][name]
        print(f"{name:>24} {active:9.0f} {passive:9.0f} {passive / active:15.2f}")
        rows.append({"rate": name, "ACTIVE": active, "PASSIVE": passive,
                     "PASSIVE / ACTIVE": passive / active})  # fmt: skip
    if args.out:
        print(f"wrote {write_record(args.out, rows)}")


if __name__ == "__main__":
    main()
