# The intact Go2 under each kind of command: forward (defined in hardware.yaml), lateral,
# turning on the spot, and the training distribution of random commands.
conditions:
  - nominal_forward
  - {name: nominal_lateral, command: {vy: 0.3}}
  - {name: nominal_turning, command: {yaw_rate: 0.5}}
  - {name: nominal, command: random}

# The walking criteria: what "the nominal Go2 walks" means in this project (defined here
# only; `make train` stops when its periodic evaluation meets them, and
# recipes/evaluate_locomotion.py checks them under the honest evaluation: 100 trials, fall or
# any joint above 15 rad/s fails a trial). Survival alone is not walking: a robot that stands
# still survives every command, and under vy 0.3 m/s standing keeps 0.70 of tracking_xy (the
# old nominal card: tracking 0.72 at vy 0.02 m/s), so each fixed command also needs half of
# its commanded speed (the trunk's episode-mean velocity in its own frame).
criteria:
  nominal_forward: {survival: ">= 0.95", vx: ">= 0.25"}
  nominal_lateral: {survival: ">= 0.95", vy: ">= 0.15"}
  nominal_turning: {survival: ">= 0.95", yaw_rate: ">= 0.25"}
  nominal: {tracking_xy: ">= 0.7"}
