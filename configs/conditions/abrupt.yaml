# The paper's abrupt changes: walking forward at 0.5 m/s, the intact Go2's front-right leg
# restricted (scale 0.3, 0.1, locked at 0.0) or a 5 kg payload added 5 s into the episode.
# Results split before and after the change (docs/evaluation.md).
conditions:
  - {name: fr_change_0.3, command: {vx: 0.5}, change: {at_s: 5.0, joint_limit_scale: {FR: 0.3}}}
  - {name: fr_change_0.1, command: {vx: 0.5}, change: {at_s: 5.0, joint_limit_scale: {FR: 0.1}}}
  - {name: fr_change_0.0, command: {vx: 0.5}, change: {at_s: 5.0, joint_limit_scale: {FR: 0.0}}}
  - {name: payload_change_5kg, command: {vx: 0.5}, change: {at_s: 5.0, trunk_mass_offset: 5.0}}
