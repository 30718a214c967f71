#!/usr/bin/env bash
# One device call for the agents and pipeline issues: install the carried wheels, time every
# agent's fused training step at OGBench's sizes, then time one full CLI run with 4 seeds.
#   run: bash benchmarks/gpu_agents.sh   (carry .whl and .git_rev; see README "GPU runs")
set -uo pipefail
source benchmarks/device_setup.sh
timeout ${T_TRAIN:-200} python3 -m benchmarks.train_throughput --obs-dim 2 --out "$OUT/train" 2>&1 | quiet | tee "$OUT/train.log"
start=$(date +%s)
timeout ${T_RUN:-330} python3 -m hgr_mjx.train --task pointmaze-medium-navigate --agent hiql-contrastive --seeds 4 \
  --out "$OUT/run" 2>&1 | quiet | tr '\r' '\n' | grep --line-buffered -v "it/s\]$" | tail -n 40 | tee "$OUT/run.log"
echo "end-to-end wall seconds: $(( $(date +%s) - start ))" | tee -a "$OUT/run.log"
# Batched evaluation of the trained seed-0 policy, 5 x 1000 episodes. The sequential OGBench
# comparison needs ogbench, gymnasium and dm_control carried as wheels too: set SEQ=5 then.
timeout ${T_EVAL:-120} python3 -m benchmarks.eval_throughput --run "$OUT/run" --episodes 1000 \
  --sequential-episodes ${SEQ:-0} --out "$OUT/eval" 2>&1 | quiet | tee "$OUT/eval.log"
