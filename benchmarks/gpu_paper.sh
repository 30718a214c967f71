#!/usr/bin/env bash
# One device call for the paper study: price a 4-seed HIQL step under each (matmul precision,
# compute dtype) probe, pick the fastest finite one, then run the paper rows
# (benchmarks/paper_runs.py) with it. Carry .whl, .git_rev and the datasets' runs/datasets files
# (see README "GPU runs"); a dataset that is neither carried nor left in runs/datasets by an
# earlier call on the same warm machine is generated first, timed (benchmarks/datagen.py --keep,
# results under $OUT/datagen, within T_DATA seconds each).
#   run: STEPS=100000 INTERVAL=10000 DATASETS="pointmaze-medium-navigate" bash benchmarks/gpu_paper.sh
# RUN_WITH=precision:dtype (e.g. default:bfloat16) skips the probes and runs with that pair.
# EPISODES / FINAL_EPISODES: episodes per task at each evaluation (50) and for the final policy
# (1000). All evaluation points run as one batched rollout after training. An ant episode is
# 1000 MJX steps and 8k lanes already fill the GPU, so AntMaze calls keep points x tasks x
# episodes x seeds near 8k (FINAL_EPISODES=200 with INTERVAL=STEPS/4).
# AGENT_OVERRIDES="KEY=VALUE ..." with VARIANT=NAME: a variant run, written to its own file and row.
# AHEAD_DATASETS / AHEAD_AGENTS (and AHEAD_OVERRIDES), with RUN_WITH: runs to compile ahead, with
# this call's flags. From the call's start, a background process compiles them into the persistent
# compilation cache (runs/jax_cache; paper_runs --compile-only, zeros of the recipe's shapes
# standing in for data not yet generated; log $OUT/ahead.log). A run of this call named there
# loads its program once its data exist (an ant run compiles ~130 s, about as long as its
# dataset takes to generate); one for the next call on the same warm machine is ready then.
# Beside it, this call's runs hold 70 % of the GPU memory and share the host.
# When that process compiles this call's first run (same dataset, agent and overrides), the run
# waits for its program there (T_AHEAD_WAIT, 150 s) rather than compile it twice.
set -uo pipefail
source benchmarks/device_setup.sh
export HGR_MJX_CACHE=$PWD/runs/datasets HGR_MJX_JAX_CACHE=$PWD/runs/jax_cache  # both kept while warm
datasets=${DATASETS:-pointmaze-medium-navigate} agents=${AGENTS:-hiql hiql-contrastive gcbc}  # the defaults, set once
ahead_agents=${AHEAD_AGENTS:-hiql}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
run_flags() {  # the flags every run of this call shares: run_flags PRECISION DTYPE
  echo --seeds ${SEEDS:-4} --steps ${STEPS:-1000000} --eval-interval ${INTERVAL:-100000} \
    --eval-episodes ${EPISODES:-50} --final-eval-episodes ${FINAL_EPISODES:-1000} --matmul-precision $1 --compute-dtype $2
}
overrides() { for kv in "$@"; do printf -- '--agent %s ' "$kv"; done; }
if [[ -n "${AHEAD_DATASETS:-}" ]]; then
  [[ -n "${RUN_WITH:-}" ]] || { echo "AHEAD_DATASETS needs RUN_WITH (the runs' precision and dtype)"; exit 1; }
  export XLA_PYTHON_CLIENT_MEM_FRACTION=0.7  # this call's processes; the background allocates as it goes
  XLA_PYTHON_CLIENT_PREALLOCATE=false XLA_PYTHON_CLIENT_MEM_FRACTION=0.2 python3 -m benchmarks.paper_runs \
    --datasets $AHEAD_DATASETS --agents $ahead_agents $(run_flags ${RUN_WITH%%:*} ${RUN_WITH##*:}) \
    $(overrides ${AHEAD_OVERRIDES:-}) --compile-only 2>&1 | quiet > "$OUT/ahead.log" &
  ahead_pid=$!
fi
for dataset in $datasets; do  # --keep: generates only what is missing
  timeout ${T_DATA:-240} python3 -m benchmarks.datagen --dataset $dataset-v0 --keep --no-compress --out "$OUT/datagen" \
    2>&1 | quiet | tee -a "$OUT/datagen.log"
done
if [[ " ${AHEAD_DATASETS:-} " == *" ${datasets%% *} "* && " $ahead_agents " == *" ${agents%% *} "* \
      && "${AHEAD_OVERRIDES:-}" == "${AGENT_OVERRIDES:-}" ]]; then  # the background compiles this call's first run:
  first="'dataset': '${datasets%% *}', 'agent': '${agents%% *}'"  # it waits (T_AHEAD_WAIT s at most) for its program
  for (( t = 0; t < ${T_AHEAD_WAIT:-150}; t += 2 )); do
    grep -q "$first" "$OUT/ahead.log" 2>/dev/null || ! kill -0 $ahead_pid 2>/dev/null && break
    sleep 2
  done
  echo "waited ${t} s for the background compile of the first run" | tee -a "$OUT/probe.log"
fi
probes=${PROBES:-default:float32 default:bfloat16}
[[ -n "${RUN_WITH:-}" ]] && probes=""
for probe in $probes; do
  prec=${probe%%:*} dtype=${probe##*:}
  timeout ${T_PROBE:-60} python3 -m benchmarks.train_throughput --agents ${PROBE_AGENTS:-hiql} --seeds 4 \
    --scan-steps 500 --repeats 1 --matmul-precision $prec --compute-dtype $dtype --out "$OUT/probe/$prec-$dtype" \
    2>&1 | quiet | grep --line-buffered "^{" | tee -a "$OUT/probe.log"
done
read prec dtype < <(python3 - "$OUT/probe" "${RUN_WITH:-}" <<'PY'
import glob, json, sys
if sys.argv[2]:
    print(*sys.argv[2].split(':'))
    sys.exit()
rows = [r for f in glob.glob(sys.argv[1] + '/*/*.json') for r in json.load(open(f))['rows']
        if r['finite'] and r['agent'] == 'hiql']
best = max(rows, key=lambda r: r['steps_per_s']) if rows else dict(matmul_precision='default', compute_dtype='float32')
print(best['matmul_precision'], best['compute_dtype'])
PY
)
echo "runs use matmul precision $prec, compute dtype $dtype" | tee -a "$OUT/probe.log"
# the runs get what is left of T_TOTAL (default 580 s: a device call's 600 less the copy back)
left=$(( ${T_TOTAL:-580} - SECONDS ))
(( left > 60 )) || { echo "only ${left} s of T_TOTAL left after the data and probes: no runs"; exit 1; }
timeout $left python3 -m benchmarks.paper_runs --datasets $datasets \
  --agents $agents $(run_flags $prec $dtype) --out "$OUT/paper" \
  ${VARIANT:+--variant $VARIANT} $(overrides ${AGENT_OVERRIDES:-}) 2>&1 | quiet | tee "$OUT/paper.log"
if [[ -n "${AHEAD_DATASETS:-}" ]]; then  # the background must not outlive the call
  left=$(( ${T_TOTAL:-580} - SECONDS ))
  (( left > 0 )) && timeout $left tail --pid=$ahead_pid -f /dev/null
  grep -h "compiled_into_cache_s\|Error" "$OUT/ahead.log"
fi
