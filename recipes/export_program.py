"""Export a shipped (or trained) policy's mean action with ``torch.export`` (``.pt2``).

python recipes/export_program.py base_policy adapter_explicit runs/export    # the adaptive pair
python recipes/export_program.py base_policy none runs/export                # the oracle policy
python recipes/export_program.py <policy.pt> <adapter.pt> <out dir>          # files work too

Writes ``<out>/<name>.pt2`` (reload: ``embodyrl.modules.export.load_exported``) and
``<out>/<name>.json``: the input keys in call order with their shapes, the source files'
sha256 and the largest difference from the eager policy (refused above 1e-5). ``--compile``
also writes ``<out>/<name>_aoti.pt2``, the same policy compiled ahead of time for this CPU
(AOTInductor: about 5x faster at batch 1 for the adaptive policy in
``benchmarks/policy_latency.py``; needs g++; see ``embodyrl.modules.compiled``).
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import argparse
import json
from pathlib import Path

import torch

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.io import file_sha256
from embodyrl.modules.adaptive_policy import load_adaptive_policy
from embodyrl.modules.compiled import compile_mean_action
from embodyrl.modules.export import write_export
from embodyrl.modules.loading import load_policy
from embodyrl.zoo import resolve


@exit_on_bad_input
def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", help="a zoo name (base_policy) or a policy checkpoint")
    parser.add_argument("adapter", help="a zoo name (adapter_explicit), a checkpoint, or none")
    parser.add_argument("out", type=Path, help="the folder the program goes to")
    parser.add_argument("--compile", action="store_true", help="also an AOTInductor package")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # tracing needs no threads; the machine may be shared
    policy_file = resolve(args.policy, kind="policy", key="policy")
    sources = {"policy": {"path": str(policy_file), "sha256": file_sha256(policy_file)}}
    if args.adapter == "none":
        actor, _ = load_policy(policy_file)
        name = "oracle_policy"
    else:
        adapter_file = resolve(args.adapter, kind="adapter", key="adapter")
        sources["adapter"] = {"path": str(adapter_file), "sha256": file_sha256(adapter_file)}
        actor, _ = load_adaptive_policy(policy_file, adapter_file)
        name = "adaptive_policy"
    info = {**write_export(actor.eval(), args.out / f"{name}.pt2"), "sources": sources}
    if args.compile:
        compile_mean_action(actor, package_path=args.out / f"{name}_aoti.pt2")
        info["compiled"] = str(args.out / f"{name}_aoti.pt2")
    (args.out / f"{name}.json").write_text(json.dumps(info, indent=2) + "\n")
    print(json.dumps(info, indent=2))
    return info


if __name__ == "__main__":
    main()
