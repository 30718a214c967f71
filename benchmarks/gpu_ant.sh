#!/usr/bin/env bash
# One device call for AntMaze: env steps/s with and without the contact budget, then the ant
# expert's PPO training run (hgr_mjx/experts/ant.py), saved under $OUT/expert.
#   run: bash benchmarks/gpu_ant.sh   (carry .whl and .git_rev; see README "GPU runs")
set -uo pipefail
source benchmarks/device_setup.sh
timeout ${T_ENV:-150} python3 -m benchmarks.env_throughput --mazes --ant-mazes medium --batches 1024 8192 32768 \
  --naive-batches 1024 --out "$OUT/env" 2>&1 | quiet | tee "$OUT/env.log"
timeout ${T_EXPERT:-400} python3 -m hgr_mjx.experts.ant --env-steps ${EXPERT_STEPS:-50000000} --out "$OUT/expert" 2>&1 \
  | quiet | tee "$OUT/expert.log"
