#!/usr/bin/env bash
# One device call for the paper study: price a HIQL step under each matmul precision, pick the
# fastest, then run the paper rows (benchmarks/paper_runs.py) with it. Carry .whl, .git_rev and
# runs/datasets (the generated .npz files; see README "GPU runs").
#   run: STEPS=100000 INTERVAL=10000 DATASETS="pointmaze-medium-navigate" bash benchmarks/gpu_paper.sh
set -uo pipefail
source benchmarks/device_setup.sh
export HGR_MJX_CACHE=$PWD/runs/datasets
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
for prec in ${PRECISIONS:-default TF32_TF32_F32 BF16_BF16_F32}; do
  timeout ${T_PROBE:-60} python3 -m benchmarks.train_throughput --agents hiql --seeds 4 --scan-steps 500 --repeats 1 \
    --matmul-precision $prec --out "$OUT/precision/$prec" 2>&1 | quiet | grep --line-buffered "^{" | tee -a "$OUT/precision.log"
done
best=$(python3 - "$OUT/precision" <<'PY'
import glob, json, sys
rows = [r for f in glob.glob(sys.argv[1] + '/*/*.json') for r in json.load(open(f))['rows'] if r['finite']]
print(max(rows, key=lambda r: r['steps_per_s'])['matmul_precision'] if rows else 'default')
PY
)
echo "matmul precision for the runs: $best" | tee -a "$OUT/precision.log"
timeout ${T_RUNS:-420} python3 -m benchmarks.paper_runs --datasets ${DATASETS:-pointmaze-medium-navigate} \
  --agents ${AGENTS:-hiql hiql-contrastive gcbc} --seeds ${SEEDS:-4} --steps ${STEPS:-1000000} \
  --eval-interval ${INTERVAL:-100000} --matmul-precision $best --out "$OUT/paper" 2>&1 | quiet | tee "$OUT/paper.log"
