"""Policy latency at batch 1 on one thread: the adaptive policy (history -> adapter -> URMA)
eager, exported (torch.export) and compiled ahead of time (AOTInductor), against the oracle
policy (URMA told its body) the same three ways. Target: the adaptive policy <= 1 ms a call.

python benchmarks/policy_latency.py [--policy base_policy] [--adapter adapter_explicit]
    [--calls 2000] [--no-compile] [--out FILE]

Compiling takes about a minute for the two policies on 2 cores (``--no-compile`` skips it).

Prints the median and p90 milliseconds per call of each (the four called in turn, round
after round) and the ratios against the eager oracle policy measured in the same run (the
machine's load moves the milliseconds, much less the ratios); report ``uptime`` beside them.
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import argparse
import os
import time

import torch

from embodyrl import zoo
from embodyrl.modules.compiled import compile_mean_action
from embodyrl.modules.export import MeanAction, example_inputs, export_mean_action
from embodyrl.reports.benchmarks import target, write_record

TARGET_MS = 1.0


def latencies_ms(fns: dict, inputs: dict, calls: int) -> dict[str, tuple[float, float]]:
    """``{name: (median, p90) ms per call}`` of every ``fns[name](*inputs[name])``, called in
    turn round after round (so a change of the machine's load hits all of them alike)."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    with torch.no_grad():
        for i in range(calls + max(20, calls // 10)):
            for name, fn in fns.items():
                t0 = time.perf_counter()
                fn(*inputs[name])
                if i >= max(20, calls // 10):  # the first rounds warm up
                    times[name].append(time.perf_counter() - t0)
    out = {}
    for name, ts in times.items():
        t = torch.tensor(ts) * 1e3
        out[name] = (t.median().item(), t.quantile(0.9).item())
    return out


def main(argv: list[str] | None = None) -> dict[str, tuple[float, float]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="base_policy")
    parser.add_argument("--adapter", default="adapter_explicit")
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--no-compile", action="store_true", help="skip AOTInductor")
    parser.add_argument("--out", default=None, help="also write the result file here")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    adaptive, _ = zoo.load_adaptive_policy(args.policy, args.adapter)
    oracle, _ = zoo.load_policy(args.policy)
    fns, inputs = {}, {}
    for name, actor in (("oracle", oracle.eval()), ("adaptive", adaptive.eval())):
        fns[f"{name} eager"] = MeanAction(actor).eval()
        fns[f"{name} exported"] = export_mean_action(actor).module()
        if not args.no_compile:
            start = time.perf_counter()
            fns[f"{name} compiled"] = compile_mean_action(actor)
            print(f"{name}: compiled in {time.perf_counter() - start:.0f} s", flush=True)
        x = example_inputs(actor, 1)
        inputs.update({key: x for key in fns if key.startswith(f"{name} ")})
    rows = latencies_ms(fns, inputs, args.calls)
    base = rows["oracle eager"][0]
    print(f"batch 1, 1 thread, {args.calls} calls; load average {os.getloadavg()[0]:.2f}")
    print(f"{'policy':>18} {'median ms':>10} {'p90 ms':>8} {'/ oracle eager':>15}")
    for name, (med, p90) in rows.items():
        print(f"{name:>18} {med:10.3f} {p90:8.3f} {med / base:15.2f}")
    best = min(med for name, (med, _) in rows.items() if name.startswith("adaptive"))
    verdict = "met" if best <= TARGET_MS else "NOT met"
    print(f"adaptive policy target <= {TARGET_MS} ms: {verdict} ({best:.3f} ms)")
    if args.out:
        table = [{"policy": name, "median ms": med, "p90 ms": p90, "/ oracle eager": med / base}
                 for name, (med, p90) in rows.items()]  # fmt: skip
        check = target(f"adaptive policy <= {TARGET_MS} ms", best, best <= TARGET_MS)
        note = f"batch 1, 1 thread, {args.calls} calls"
        print(f"wrote {write_record(args.out, table, [check], note)}")
    return rows


if __name__ == "__main__":
    main()
