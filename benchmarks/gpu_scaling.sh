#!/usr/bin/env bash
# One device call on a multi-GPU kind: seeds and evaluation episodes over 1 GPU and over all of
# them, in the same process (benchmarks/scaling.py). Carry .whl, .git_rev and the dataset files.
# 8 seeds x 1M HIQL steps take about an hour on one H100 (535 steps/s at 4 seeds, bf16), beyond
# one 10-minute call, so STEPS defaults to 20k and the record says so.
#   run: STEPS=20000 bash benchmarks/gpu_scaling.sh
set -uo pipefail
source benchmarks/device_setup.sh
export HGR_MJX_CACHE=$PWD/runs/datasets
n=$(nvidia-smi -L | wc -l)
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
timeout ${T_RUN:-560} python3 -m benchmarks.scaling --device-counts 1 $n --seeds ${SEEDS:-8} --steps ${STEPS:-20000} \
  --eval-interval ${INTERVAL:-10000} --episodes ${EPISODES:-10000} --out "$OUT" 2>&1 | quiet | tee "$OUT/scaling.log"
