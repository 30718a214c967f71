#!/usr/bin/env bash
# One device call for the foundation issue: install the carried wheels, check the install,
# time env stepping (variants side by side) and dataset generation, and leave the JSON records
# and logs under $OUT. Each stage has its own time limit so one slow compile cannot eat the call.
#   run: bash benchmarks/gpu_foundation.sh   (carry .whl and .git_rev; see README "GPU runs")
set -uo pipefail
source benchmarks/device_setup.sh
python3 -c "import jax, mujoco, flax; print(jax.__version__, mujoco.__version__, flax.__version__, jax.devices())" 2>&1 | quiet | tee "$OUT/versions.txt"
timeout ${T_ENV:-130} python3 -m benchmarks.env_throughput --variants scan+pairs scan+pairs+ls --mazes medium \
  --batches 8192 65536 --out "$OUT/medium" 2>&1 | quiet | tee "$OUT/env_medium.log"
timeout ${T_DATA:-70} python3 -m benchmarks.datagen --dataset pointmaze-medium-navigate-v0 --out "$OUT" 2>&1 | quiet | tee "$OUT/datagen.log"
timeout ${T_GIANT:-70} python3 -m benchmarks.env_throughput --variants scan+pairs+ls --mazes giant \
  --batches 8192 65536 --out "$OUT/giant" 2>&1 | quiet | tee "$OUT/env_giant.log"
