# @package _global_
# The paper's adapter size: per-joint embedding F = 128 (about 4x the CPU default's compute).
run_name: adapter_sl_paper
adapter:
  embed_dim: 128
  head_hidden: 128
