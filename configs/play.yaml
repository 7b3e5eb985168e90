# Watch a policy: one captioned episode of one condition, headless (GIF) or in MuJoCo's viewer.
#   python recipes/play.py policy=base_policy condition=fr_leg_0.1
#   python recipes/play.py policy=base_policy adapter=adapter_explicit condition=fr_leg_0.1
#   python recipes/play.py policy=base_policy condition=payload_5kg viewer=true  # needs a display
policy: nominal_policy    # a shipped model (embodyrl.zoo) or a checkpoint file
adapter: null             # a shipped adapter or adapter checkpoint: the adaptive policy runs,
                          # its estimate beside the truth in the caption
condition: nominal_forward  # a condition name from configs/conditions/*.yaml, or an inline mapping
description: true         # without an adapter: true (Oracle), nominal (No Adaptation), adaptable
steps: 250                # control steps (50 Hz): 250 = 5 s
every: 2                  # render every n-th step (GIF at real time)
width: 320
height: 240
seed: 0                   # seeds the reset (start pose) and sensor noise
viewer: false             # true: open MuJoCo's interactive viewer instead of writing a GIF
out: null                 # the GIF's path; default runs/play/<condition>_<policy or adapter>.gif
