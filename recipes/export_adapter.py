"""Export a trained adapter run as an artifact folder with a model card.

python recipes/export_adapter.py runs/adapter_sl/<run> artifacts/adapter_explicit_lstm
python recipes/export_adapter.py runs/adapter_sl/<run> artifacts/adapter_latent_lstm --notes "..."
python recipes/export_adapter.py --render artifacts/adapter_explicit_lstm   # card only (eval.json)

Writes ``adapter.pt`` (the run's ``best.pt``), ``metrics.csv``, ``dataset_card.json``,
``training.json``, ``MODEL_CARD.md`` and ``learning_curve.png``
(:mod:`embodyrl.reports.adapter_card`).
"""

from __future__ import annotations

import argparse

from embodyrl.reports.adapter_card import export_adapter, render_adapter_card


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", nargs="?", help="adapter run folder (holds best.pt, metrics.csv)")
    parser.add_argument("out", nargs="?", help="artifact folder to write")
    parser.add_argument("--notes", default="", help="text put at the top of the card")
    parser.add_argument("--render", metavar="DIR", help="only re-render DIR's card from its files")
    args = parser.parse_args(argv)
    if args.render:
        print(render_adapter_card(args.render))
        return
    if args.run is None or args.out is None:
        parser.error("give the run folder and the output folder (or --render OUT)")
    try:
        print(export_adapter(args.run, args.out, notes=args.notes))
    except FileNotFoundError as e:
        raise SystemExit(f"error: {e}") from None


if __name__ == "__main__":
    main()
