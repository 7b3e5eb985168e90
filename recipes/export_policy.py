"""Export a trained PPO run as a shipped-model folder, or convert one checkpoint.

python recipes/export_policy.py runs/<run>/checkpoints/latest.pt artifacts/<name>
python recipes/export_policy.py --pipeline implicit artifacts/implicit_policy   # a pipeline's
python recipes/export_policy.py --convert runs/<run>/checkpoints/latest.pt policy.pt
python recipes/evaluate_locomotion.py checkpoint=... export_dir=...  # with a test evaluation

An export writes the inference checkpoint ``policy.pt`` (weights, model and env config; no
optimiser, env or RNG state: :mod:`embodyrl.inference`), ``metrics.csv``, the learning curve
and the frozen lineage; ``--pipeline <name>`` exports that pipeline's last stage with its
lineage (the rebuild command, each stage's name and command) and every stage's metrics.
``--convert`` writes only the inference checkpoint.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.inference import convert_checkpoint
from embodyrl.provenance import check_lineage_parent
from embodyrl.reports.model_card import export_training
from embodyrl.reports.pipeline_lineage import export_pipeline_policy


@exit_on_bad_input
def main(argv: list[str] | None = None) -> Path:
    """Parse the command line and export; a bad input ends with one ``error:`` line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path, nargs="?", help="a PPO checkpoint (.pt)")
    parser.add_argument("out", type=Path, help="the artifact folder (or, --convert, the file)")
    parser.add_argument("--convert", action="store_true", help="only write the inference file")
    parser.add_argument("--pipeline", help="export this PPO pipeline's policy (no checkpoint)")
    parser.add_argument(
        "--lineage-parent",
        type=Path,
        default=None,
        help="where the checkpoint's init_from parent lives now, if it has moved",
    )
    args = parser.parse_args(argv)
    if args.pipeline is not None:
        if args.checkpoint is not None or args.convert or args.lineage_parent is not None:
            parser.error("--pipeline takes only the artifact folder (its stages are the lineage)")
        state = export_pipeline_policy(args.pipeline, args.out)
    elif args.checkpoint is None or not args.checkpoint.is_file():
        parser.error(f"checkpoint {args.checkpoint} does not exist")
    elif args.convert:
        convert_checkpoint(args.checkpoint, args.out)
        print(f"wrote {args.out} ({args.out.stat().st_size / 2**20:.1f} MB)")
        return args.out
    else:
        check_lineage_parent(args.lineage_parent, "--lineage-parent")
        state = export_training(args.checkpoint, args.out, args.lineage_parent)
    c = state["counters"]
    print(
        f"wrote {args.out}/policy.pt: {c['iteration']} iterations, {c['frames']:,} frames, "
        f"{c['wall_clock_s'] / 60:.1f} min"
    )
    return args.out


if __name__ == "__main__":
    main()
