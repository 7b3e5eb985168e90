#!/bin/bash
# The one prepared GPU check (docs/gpu.md): the device, the packages, the Warp tests, MJWarp on
# CUDA against the C engine, and the env and PPO throughput at N in {1024, 4096, 8192, 16384}
# as ratios against the C engine in the same run. Everything goes under $OUT (default
# runs/gpu_check); each step's exit status is in $OUT/status.txt, so one failure does not hide
# the rest.   OUT=runs/gpu_check PYTHON=.venv/bin/python bash benchmarks/gpu_check.sh
set -u
OUT=${OUT:-runs/gpu_check}
PY=${PYTHON:-python}
mkdir -p "$OUT"
export MUJOCO_GL=${MUJOCO_GL:-egl}
step() {  # step NAME COMMAND...: run it, log to $OUT/NAME.txt, record its status and time
  local name=$1; shift
  local t0=$SECONDS
  "$@" > "$OUT/$name.txt" 2>&1
  echo "$name rc=$? $((SECONDS - t0))s" | tee -a "$OUT/status.txt"
}
step device nvidia-smi
step versions "$PY" -c "import torch, mujoco, warp, mujoco_warp; print('torch', torch.__version__, 'cuda', torch.cuda.is_available(), torch.cuda.get_device_name() if torch.cuda.is_available() else '-'); print('mujoco', mujoco.__version__, 'warp', warp.__version__, 'mujoco_warp', getattr(mujoco_warp, '__version__', '?'))"
step warp_tests "$PY" -m pytest -q -m warp tests/sim
step equivalence_cuda "$PY" benchmarks/warp_equivalence.py --warp-device cuda --out "$OUT/equivalence_cuda.json"
step env_throughput "$PY" benchmarks/env_throughput.py --backend warp --warp-device cuda --num-envs 1024 4096 8192 16384 --steps 100
step ppo_throughput "$PY" benchmarks/ppo_throughput.py --backend warp --warp-device cuda num_envs=4096
cat "$OUT/status.txt"
