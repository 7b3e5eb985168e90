# The shipped base policy (artifacts/base_policy) from scratch: the eight PPO stages that
# built it, each started from the previous stage's weights (init_from), with the frame counts
# those stages ran (they were stopped by max_minutes; here each runs its frames exactly).
# About 90M frames, ~7 h on 2 cores. Run it again to continue: finished stages are skipped and
# the interrupted one resumes from its checkpoint.
#   python recipes/ppo_urma.py pipeline=base_policy
#   python recipes/ppo_urma.py pipeline=base_policy pipeline.run_dir=runs/pipelines/base_policy_2
# The stages' settings are today's presets: diffed against each stage's saved config (commit
# 1d7f65d), they differ only in max_minutes, threads and keys added later at their defaults.
name: base_policy
run_dir: runs/pipelines/base_policy
stages:
  - name: nominal              # walk on the nominal Go2 (light randomisation)
    # preset=nominal now carries make_train's task settings (sensor noise, axis-only commands,
    # the joint-speed penalty, the criteria stop); this stage ran without them: undo them here.
    overrides: [preset=nominal, max_minutes=null, total_frames=9_461_760, stop_at_criteria=false,
                eval.every=25, eval.criteria=null, env.sensor_noise.enabled=false,
                env.commands.axis_only_prob=0.0, env.rewards.scales.hardware_joint_speed=0.0]
  - name: embodiment_curriculum  # full randomisation, every term on the curriculum (stage 1)
    overrides: [preset=embodiment, max_minutes=null, total_frames=4_890_624,
                randomization.terms.joint_limit_scale.curriculum=true,
                randomization.terms.trunk_mass_offset.curriculum=true,
                eval.every=25, "eval.conditions=[]"]
  - name: embodiment           # the identified parameters at full range from the start
    overrides: [preset=embodiment, max_minutes=null, total_frames=15_974_400]
  - name: base                 # hardware speed limit, sensor noise, lateral and yaw commands
    overrides: [preset=base, max_minutes=null, total_frames=11_403_264, threads=2]
  - name: base_heading         # world-frame heading reward, mid-episode body changes
    overrides: [preset=base_heading, max_minutes=null, total_frames=9_240_576, threads=2]
  - name: base_drift           # heading drift for the critic, the 15 rad/s termination
    overrides: [preset=base_drift, max_minutes=null, total_frames=17_203_200, threads=2]
  - name: base_settle          # a learning rate that decays to zero
    overrides: [preset=base_settle, max_minutes=null, threads=2]
  - name: base_trim            # the heading terms doubled: the shipped policy
    overrides: [preset=base_trim, max_minutes=null, threads=2]
