"""Export a trained adapter run as an artifact folder with a model card.

python recipes/export_adapter.py runs/adapter_sl/<run> artifacts/adapter_explicit
python recipes/export_adapter.py runs/adapter_sl/<run> artifacts/adapter_latent --notes "..."
python recipes/export_adapter.py --pipeline adapter_explicit artifacts/adapter_explicit  # + lineage
python recipes/export_adapter.py --render artifacts/adapter_explicit   # card only (eval.json)
python recipes/export_adapter.py --convert runs/adapter_sl/<run>/best.pt adapter.pt \
    --base-policy artifacts/base_policy/policy.pt   # inference file, re-pointed at the policy

Writes ``adapter.pt`` (the inference form of the run's ``best.pt``, :mod:`embodyrl.inference`),
``metrics.csv``, ``dataset_card.json``, ``training.json``, ``MODEL_CARD.md`` and
``learning_curve.png`` (:mod:`embodyrl.reports.adapter_card`); with ``--pipeline`` also
``lineage.json`` and the training stages' metrics merged (:mod:`embodyrl.reports.pipeline_lineage`).
"""

from __future__ import annotations

import argparse

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.inference import convert_checkpoint
from embodyrl.reports.adapter_card import export_adapter, render_adapter_card
from embodyrl.reports.pipeline_lineage import export_pipeline_adapter


@exit_on_bad_input
def main(argv: list[str] | None = None) -> None:
    """Parse the command line and export; a bad input ends with one ``error:`` line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", help="adapter run folder (holds best.pt, metrics.csv)")
    parser.add_argument("out", nargs="?", help="artifact folder to write")
    parser.add_argument("--notes", default="", help="text put at the top of the card")
    parser.add_argument("--render", metavar="DIR", help="only re-render DIR's card from its files")
    parser.add_argument("--pipeline", metavar="NAME", help="export pipeline NAME's adapter to OUT")
    parser.add_argument("--convert", action="store_true", help="RUN OUT: a checkpoint and a file")
    parser.add_argument("--base-policy", help="--convert: the converted policy it ships with")
    args = parser.parse_args(argv)
    if args.convert:
        if args.run is None or args.out is None:
            parser.error("--convert needs the checkpoint and the file to write")
        convert_checkpoint(args.run, args.out, base_policy=args.base_policy)
        print(f"wrote {args.out}")
        return
    if args.render:
        print(render_adapter_card(args.render))
        return
    if args.pipeline:
        out = args.out or args.run  # OUT alone is the one positional argument
        if out is None:
            parser.error("--pipeline NAME needs the output folder")
        print(export_pipeline_adapter(args.pipeline, out, notes=args.notes))
        return
    if args.run is None or args.out is None:
        parser.error("give the run folder and the output folder (or --render OUT)")
    print(export_adapter(args.run, args.out, notes=args.notes))


if __name__ == "__main__":
    main()
