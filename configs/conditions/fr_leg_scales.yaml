# The front-right leg's joint-limit scale across the training range (0 ... 0.5), walking forward
# at 0.5 m/s: where a restriction starts to reach the gait. The paper's hardware scales 0.1 and
# 0.3 are in `hardware`, 0.0 in `locked_legs`.
conditions:
  - {name: fr_leg_0.15, joint_limit_scale: {FR: 0.15}, command: {vx: 0.5}}
  - {name: fr_leg_0.2, joint_limit_scale: {FR: 0.2}, command: {vx: 0.5}}
  - {name: fr_leg_0.25, joint_limit_scale: {FR: 0.25}, command: {vx: 0.5}}
  - {name: fr_leg_0.4, joint_limit_scale: {FR: 0.4}, command: {vx: 0.5}}
  - {name: fr_leg_0.5, joint_limit_scale: {FR: 0.5}, command: {vx: 0.5}}
