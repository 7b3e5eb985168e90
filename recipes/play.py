"""Watch a policy on one condition: a captioned GIF (headless) or MuJoCo's viewer.

python recipes/play.py policy=base_policy condition=fr_leg_0.1
python recipes/play.py policy=base_policy adapter=adapter_explicit condition=fr_leg_0.1
python recipes/play.py policy=base_policy description=nominal condition=payload_5kg
python recipes/play.py policy=runs/.../checkpoints/latest.pt   # any checkpoint file
python recipes/play.py policy=base_policy viewer=true     # interactive, needs a display

The caption names the condition, the command, what the policy is told (a description or the
adapter; an implicit policy is told nothing and reads its history window) and, with an
explicit adapter, its estimate beside the truth. The body is the
condition's with everything else nominal; the env is the policy's own training config.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.config_utils import to_plain
from embodyrl.eval.play import check_play_config, play
from embodyrl.logging import write_gif


@hydra.main(config_path="../configs", config_name="play", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    settings = check_play_config(to_plain(cfg))
    episode, frames, fps = play(settings)
    if frames is None:
        return
    out = Path(settings.out)
    write_gif(frames, out, fps=fps)
    print(f"wrote {out} ({len(frames)} frames, {out.stat().st_size / 1e6:.2f} MB)")
    print("\n".join(episode.captions[-1]))


if __name__ == "__main__":
    main()
