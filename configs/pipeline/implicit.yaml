# The implicit end-to-end baseline (the paper's model (i); configs/actor/implicit.yaml) trained
# as the base policy was after its nominal stage: stages 2-8 of configs/pipeline/base_policy.yaml
# (the same presets, randomisation schedule and frame counts: 80,830,464 frames, ~6 h on 2
# cores for URMA; the implicit policy's update is slower), each with +actor=implicit, the first
# started from the nominal policy. Its card then compares like with like.
#   python recipes/ppo_urma.py pipeline=implicit
# One stage with a budget of your choice instead: python recipes/ppo_urma.py preset=implicit
name: implicit
run_dir: runs/pipelines/implicit
stages:
  - name: embodiment_curriculum
    overrides: [preset=embodiment, +actor=implicit, init_from=artifacts/nominal_policy/policy.pt,
                max_minutes=null, total_frames=4_890_624,
                randomization.terms.joint_limit_scale.curriculum=true,
                randomization.terms.trunk_mass_offset.curriculum=true,
                eval.every=25, "eval.conditions=[]"]
  - name: embodiment
    overrides: [preset=embodiment, +actor=implicit, max_minutes=null, total_frames=15_974_400]
  - name: base
    overrides: [preset=base, +actor=implicit, max_minutes=null, total_frames=11_403_264, threads=2]
  - name: base_heading
    overrides: [preset=base_heading, +actor=implicit, max_minutes=null, total_frames=9_240_576,
                threads=2]
  - name: base_drift
    overrides: [preset=base_drift, +actor=implicit, max_minutes=null, total_frames=17_203_200,
                threads=2]
  - name: base_settle
    overrides: [preset=base_settle, +actor=implicit, max_minutes=null, threads=2]
  - name: base_trim
    overrides: [preset=base_trim, +actor=implicit, max_minutes=null, threads=2]
