#!/usr/bin/env bash
# A paper row longer than one device call (a 4-seed 1M-step HIQL run): `hgr_mjx.train` stops itself
# with a checkpoint before this call's time is up (--stop-after), and the same command, called again
# on the same warm machine (runs/ stays there while it is warm), resumes it, until it finishes.
# Then benchmarks/paper_from_run.py writes its row to $OUT/paper, and the run's own files
# (eval.json, segments.json, success.png) come back under $OUT/run.
#   run: DATASET=pointmaze-medium-navigate AGENT=hiql bash benchmarks/gpu_long_run.sh
#        (carry .whl and .git_rev), then the same again, at once, while it prints "continue".
# STEPS (1000000), SEEDS (4), FINAL_EPISODES (1000), T_TOTAL (this call's seconds, 570),
# AGENT_OVERRIDES="KEY=VALUE ..." with VARIANT=NAME (its own run directory and row). bfloat16
# activations, as the other paper rows; datasets as gpu_paper.sh (generated into runs/datasets).
# A run stopped in an earlier session goes on here once its parts are carried in under
# runs/ship/<run name> (benchmarks/ship_run.sh): they are checked and unpacked first.
set -uo pipefail
source benchmarks/device_setup.sh
export HGR_MJX_CACHE=$PWD/runs/datasets HGR_MJX_JAX_CACHE=$PWD/runs/jax_cache  # both kept while warm
dataset=${DATASET:-pointmaze-medium-navigate} agent=${AGENT:-hiql}
name=${dataset}_${agent}${VARIANT:+_$VARIANT} && run=runs/long/$name
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
if [[ ! -d $run && -d runs/ship/$name ]]; then
  bash benchmarks/ship_run.sh in $name || exit 1
fi
timeout ${T_DATA:-240} python3 -m benchmarks.datagen --dataset $dataset-v0 --keep --no-compress --out "$OUT/datagen" \
  2>&1 | quiet | tee -a "$OUT/datagen.log" | tail -2
over=(--agent.compute_dtype=bfloat16)
[[ $agent == hiql-contrastive ]] && over+=(--pretrain.compute_dtype=bfloat16)
for kv in ${AGENT_OVERRIDES:-}; do over+=(--agent.$kv); done
left=$(( ${T_TOTAL:-570} - SECONDS - ${T_FINAL:-60} ))  # T_FINAL: the final evaluation and plots
(( left > 60 )) || { echo "only ${left} s left after the data: no training"; exit 1; }
python3 -m hgr_mjx.train --task $dataset --agent $agent --seeds ${SEEDS:-4} --steps ${STEPS:-1000000} \
  --final-eval-episodes ${FINAL_EPISODES:-1000} --out $run --resume --stop-after $left "${over[@]}" 2>&1 \
  | quiet | tr '\r' '\n' | grep --line-buffered -v '^ *$' > "$OUT/train.log"
status=${PIPESTATUS[0]}
grep -v "it/s\]\|s/it\]" "$OUT/train.log" | tail -25
mkdir -p "$OUT/run" && cp $run/eval.json $run/segments.json "$OUT/run/" 2>/dev/null
if (( status == 3 )); then
  echo "continue: $run stopped at its checkpoint; call again with the same command (the machine must still be warm)"
elif (( status == 0 )); then
  cp $run/success.png "$OUT/run/"
  python3 -m benchmarks.paper_from_run $run --out "$OUT/paper" ${VARIANT:+--variant $VARIANT}
else
  echo "hgr_mjx.train failed with status $status (see train.log)"; exit $status
fi
