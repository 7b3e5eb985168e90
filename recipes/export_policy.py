"""Export a trained PPO checkpoint without a test evaluation: policy.pt, metrics.csv, the
learning curve and the frozen lineage (for a run judged on the validation seed only, e.g. one
whose checkpoints ``recipes/select_checkpoint.py`` did not select).

python recipes/export_policy.py runs/ppo_urma_base_select/<run>/checkpoints/latest.pt \
    artifacts/ppo_urma_base_select
python recipes/evaluate_locomotion.py checkpoint=... export_dir=...  # with a test evaluation
"""

from __future__ import annotations

import argparse
from pathlib import Path

from embodyrl.reports.model_card import export_training


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path, help="a PPO checkpoint (.pt)")
    parser.add_argument("out_dir", type=Path, help="the artifact folder to write")
    parser.add_argument(
        "--lineage-parent",
        type=Path,
        default=None,
        help="where the checkpoint's init_from parent lives now, if it has moved",
    )
    args = parser.parse_args(argv)
    if not args.checkpoint.is_file():
        parser.error(f"checkpoint {args.checkpoint} does not exist")
    state = export_training(args.checkpoint, args.out_dir, args.lineage_parent)
    c = state["counters"]
    print(
        f"wrote {args.out_dir}/policy.pt: {c['iteration']} iterations, {c['frames']:,} frames, "
        f"{c['wall_clock_s'] / 60:.1f} min"
    )
    return args.out_dir


if __name__ == "__main__":
    main()
