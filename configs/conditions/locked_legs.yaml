# Each single leg locked at its home pose (joint-limit scale 0.0), walking forward at 0.5 m/s.
conditions:
  - {name: fl_locked, joint_limit_scale: {FL: 0.0}, command: {vx: 0.5}}
  - {name: fr_locked, joint_limit_scale: {FR: 0.0}, command: {vx: 0.5}}
  - {name: rl_locked, joint_limit_scale: {RL: 0.0}, command: {vx: 0.5}}
  - {name: rr_locked, joint_limit_scale: {RR: 0.0}, command: {vx: 0.5}}
