#!/usr/bin/env bash
# One short device call: where HIQL's step time goes (profiler trace summed by kernel), at 1 and 4 seeds.
#   run: bash benchmarks/gpu_profile.sh   (carry .whl and .git_rev)
set -uo pipefail
source benchmarks/device_setup.sh
for s in 4 1; do
  timeout ${T_PROF:-90} python3 -m benchmarks.step_profile --agent hiql --seeds $s --scan-steps 100 --top 30 \
    --out "$OUT/profile" 2>&1 | quiet | tee -a "$OUT/profile.log"
done
