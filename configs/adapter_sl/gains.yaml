# @package _global_
# An explicit adapter that also estimates each joint's PD gains (Kp, Kd). The paper's explicit
# targets are the four adaptable columns; but the base policy's description carries the gains,
# the randomisation draws them (0.5-1.5 in training, 0.9-1.1 in the evaluation band) and a
# third of the Oracle's lead over No Adaptation on the base policy is theirs (the `adaptable` probe's
# ceiling, docs/results.md). Needs a dataset that stores them (collected by this code).
run_name: adapter_sl_gains
adapter:
  representation: explicit
  columns: [nominal, torque_limit, kp, kd, range_min, range_max]
