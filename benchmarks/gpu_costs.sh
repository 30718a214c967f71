#!/usr/bin/env bash
# One device call that prices the paper study: agent steps/s at 1 and 4 seeds (512x3, batch
# 1024), batched evaluation seconds against batch size, and env stepping with the solver cap,
# with and without XLA command buffers for while loops.
#   run: bash benchmarks/gpu_costs.sh   (carry .whl and .git_rev; see README "GPU runs")
set -uo pipefail
source benchmarks/device_setup.sh
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
timeout ${T_TRAIN:-200} python3 -m benchmarks.train_throughput --agents hiql hiql-contrastive gcbc --seeds 4 1 \
  --scan-steps 1000 --repeats 2 --out "$OUT/train" 2>&1 | quiet | tee "$OUT/train.log"
timeout ${T_EVAL:-120} python3 -m benchmarks.eval_throughput --agent hiql --episodes 200 2000 \
  --sequential-episodes 0 --out "$OUT/eval" 2>&1 | quiet | tee "$OUT/eval.log"
timeout ${T_ENV:-100} python3 -m benchmarks.env_throughput --mazes medium --variants scan+pairs+ls scan+pairs+ls+it4 \
  --batches 1024 8192 --repeats 2 --out "$OUT/env" 2>&1 | quiet | tee "$OUT/env.log"
XLA_FLAGS="--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL" timeout ${T_CB:-60} python3 -m benchmarks.env_throughput \
  --mazes medium --variants scan+pairs+ls+it4 --batches 1024 --repeats 2 --out "$OUT/env_cb" 2>&1 | quiet | tail -n 5 \
  | tee "$OUT/env_cb.log"
