# Each of the other legs at 0.1 of its range (FR 0.1 is in `hardware`), walking forward at
# 0.5 m/s: restrictions that act on the base policies' gait and that one step of the state does
# not name (docs/results.md, "What the policy's own observations already name").
conditions:
  - {name: fl_leg_0.1, joint_limit_scale: {FL: 0.1}, command: {vx: 0.5}}
  - {name: rl_leg_0.1, joint_limit_scale: {RL: 0.1}, command: {vx: 0.5}}
  - {name: rr_leg_0.1, joint_limit_scale: {RR: 0.1}, command: {vx: 0.5}}
