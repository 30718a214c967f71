#!/usr/bin/env bash
# One device call for (part of) the ablation study of hiql-contrastive (benchmarks/ablations.py):
# the variants in $VARIANTS (comma-separated, as names have spaces), 4 seeds each, results into
# $OUT/ablations tagged $TAG, so that several calls make one study (benchmarks/paper_report.py
# merges them). Carry .whl, .git_rev and runs/datasets/pointmaze-medium-navigate-v0.* (see README
# "GPU runs").
#   run: STEPS=50000 VARIANTS="base,H=5,H=10,H=50,H=100" TAG=horizon bash benchmarks/gpu_ablations.sh
set -uo pipefail
source benchmarks/device_setup.sh
export HGR_MJX_CACHE=$PWD/runs/datasets
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
IFS=, read -ra variants <<< "${VARIANTS:-base}"
timeout ${T_RUNS:-570} python3 -m benchmarks.ablations --variants "${variants[@]}" --tag ${TAG:-all} \
  --seeds ${SEEDS:-4} --steps ${STEPS:-50000} --eval-interval ${INTERVAL:-10000} \
  --compute-dtype ${DTYPE:-bfloat16} --out "$OUT/ablations" 2>&1 | quiet | tee "$OUT/ablations.log"
