#!/usr/bin/env bash
# One device call for AntMaze, in stages ($STAGES, default "env expert data"):
#   env:    antmaze env steps/s with and without the contact budget and the solver caps;
#   expert: the ant expert's PPO training run (hgr_mjx/experts/ant.py) for EXPERT_MINUTES of
#           training (or EXPERT_STEPS env steps), continued from $RESUME when set (e.g. the
#           package's hgr_mjx/experts/ant), saved with its quality (speed along the commanded
#           direction, healthy fraction) and its train state, and packed into $OUT/expert.tar.gz
#           (a device call returns single files only; unpack: tar xzf expert.tar.gz -C hgr_mjx/experts);
#   data:   time to record antmaze-medium-navigate with the expert (the one this call trained,
#           in runs/expert, else the package's), and the goals it reaches per 1000-step episode.
#   run: bash benchmarks/gpu_ant.sh   (carry .whl and .git_rev; see README "GPU runs")
#   e.g. STAGES="expert data" EXPERT_MINUTES=5 bash benchmarks/gpu_ant.sh
set -uo pipefail
source benchmarks/device_setup.sh
stages=" ${STAGES:-env expert data} "
if [[ $stages == *" env "* ]]; then
  timeout ${T_ENV:-200} python3 -m benchmarks.env_throughput --mazes --ant-mazes medium --batches ${ENV_BATCHES:-1024 8192 32768} \
    --naive-batches 1024 --steps 20 --repeats 1 --out "$OUT/env" 2>&1 | quiet | tee "$OUT/env.log"
fi
if [[ $stages == *" expert "* ]]; then
  resume=()
  [[ -n "${RESUME:-}" ]] && resume=(--resume "$RESUME")
  minutes=${EXPERT_MINUTES:-5}
  # the budget covers training only: allow for the compile, the quality measurement and the save
  timeout $(python3 -c "print(int(60 * $minutes + 200))") python3 -m hgr_mjx.experts.ant \
    --env-steps ${EXPERT_STEPS:-200000000} --max-minutes $minutes "${resume[@]}" --out runs/expert \
    --archive runs/expert.tar.gz 2>&1 | quiet | tee "$OUT/expert.log"
  cp runs/expert.tar.gz "$OUT/" 2>/dev/null
fi
if [[ $stages == *" data "* ]]; then
  expert=()
  [[ -f runs/expert/expert.json ]] && expert=(--expert runs/expert)
  timeout ${T_DATA:-100} python3 -m benchmarks.datagen --dataset ${ANT_DATASET:-antmaze-medium-navigate-v0} \
    "${expert[@]}" --out "$OUT/datagen" 2>&1 | quiet | tee "$OUT/datagen.log"
fi
