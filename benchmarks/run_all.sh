#!/usr/bin/env bash
# Every recorded GPU figure, in one go, on a machine with one GPU and hgr_mjx installed
# (`pip install -e .`): speeds into benchmarks/results/<name>_<device>.json, then the paper rows
# and ablations, then docs/results.md. Hours in all (the 1M-step rows dominate); STAGES picks parts,
# e.g. STAGES="speed" bash benchmarks/run_all.sh. Set STEPS=100000 for the 100k-step rows.
set -euo pipefail
cd "$(dirname "$0")/.."
stages=" ${STAGES:-speed data paper ablations report} "
steps=${STEPS:-1000000}
interval=$(( steps >= 1000000 ? 100000 : 10000 ))

if [[ $stages == *" speed "* ]]; then
  python -m benchmarks.env_throughput --mazes medium giant --variants naive scan scan+pairs scan+pairs+ls \
    --batches 1024 8192 65536 --naive-batches 1024 8192 --ant-mazes medium
  python -m benchmarks.env_throughput --mazes --cube-types single double --cube-batches 1024 8192
  python -m benchmarks.env_throughput --mazes --soccer-mazes arena medium --batches 1024 8192 --naive-batches 1024
  python -m benchmarks.env_throughput --mazes --humanoid-mazes medium giant --batches 1024 8192 --naive-batches 1024 \
    --humanoid-solver 8:8
  python -m benchmarks.train_throughput --agents gcbc gcivl hiql hiql-contrastive contrastive --seeds 1 4
  python -m benchmarks.train_throughput --agents hiql hiql-contrastive --seeds 4 --compute-dtype bfloat16
  # OGBench's other three agents beside HIQL, one call, ant dims (issue 39's speed check)
  python -m benchmarks.train_throughput --agents hiql gciql qrl crl --seeds 4 --obs-dim 29 --act-dim 8 --compute-dtype bfloat16
  python -m benchmarks.eval_throughput --agent hiql --episodes 200 2000 --sequential-episodes 0
  python -m benchmarks.datagen --dataset pointmaze-medium-navigate-v0 --keep
  python -m benchmarks.end_to_end --preset ogbench --seeds 1 4 --extra='--steps 100000 --eval-interval 10000'
fi
if [[ $stages == *" data "* ]]; then
  # the dribbling expert first (package dir), unless it is shipped; then the antsoccer datasets
  [[ -f hgr_mjx/experts/antball/expert.json ]] || python -m hgr_mjx.experts.antball --max-minutes 20 --keep-train-state
  for d in antsoccer-arena-stitch antsoccer-medium-navigate; do
    python -m benchmarks.datagen --dataset $d-v0 --keep --no-compress
  done
  # the humanoid expert (package dir), unless it is shipped: the training in progress resumed; then its datasets
  [[ -f hgr_mjx/experts/humanoid/expert.json ]] || python -m hgr_mjx.experts.humanoid --resume experiments/humanoid_expert \
    --max-minutes 60 --keep-train-state
  for d in humanoidmaze-medium-navigate humanoidmaze-giant-stitch; do
    python -m benchmarks.datagen --dataset $d-v0 --keep --no-compress
  done
  python -m benchmarks.contact_caps --env humanoidmaze-medium-v0 --flail-episodes 96 --steps 150 --reference-pairs 64
  for s in "16 16" "8 8"; do  # the solver caps' error on the same states (their speed: env_throughput above)
    python -m benchmarks.contact_caps --env humanoidmaze-medium-v0 --flail-episodes 96 --steps 150 --reference-pairs 64 --solver $s
  done
  python -m benchmarks.contact_caps --env antsoccer-medium-v0 --data "${HGR_MJX_CACHE:-$HOME/.cache/hgr_mjx/datasets}/antsoccer-medium-navigate-v0.npz"
  for d in pointmaze-large-stitch antmaze-medium-explore antmaze-large-explore antmaze-large-navigate; do
    python -m benchmarks.datagen --dataset $d-v0 --keep --no-compress
  done
  for t in single double; do  # the play files into the cache, and the oracle on 1000 evaluation episodes
    python -m benchmarks.cube_play --env-type $t --keep --ogbench-episodes 0 --ogbench-task-episodes 0
  done
fi
if [[ $stages == *" paper "* ]]; then
  python -m experiments.paper_runs --datasets pointmaze-medium-navigate pointmaze-large-stitch \
    --agents gcbc gcivl hiql hiql-contrastive --seeds 4 --steps $steps --eval-interval $interval
  python -m experiments.paper_runs --datasets antmaze-medium-explore antmaze-large-explore antmaze-large-navigate \
    --agents gcbc gcivl hiql hiql-contrastive --seeds 4 --steps $steps --eval-interval $interval \
    --final-eval-episodes 200 --compute-dtype bfloat16
  python -m experiments.paper_runs --datasets antsoccer-arena-stitch antsoccer-medium-navigate \
    --agents gcbc gcivl hiql hiql-contrastive --seeds 4 --steps $steps --eval-interval $interval \
    --final-eval-episodes 200 --compute-dtype bfloat16
  python -m experiments.paper_runs --datasets humanoidmaze-medium-navigate humanoidmaze-giant-stitch \
    --agents gcbc gcivl hiql hiql-contrastive --seeds 4 --steps $steps --eval-interval $interval \
    --final-eval-episodes 200 --compute-dtype bfloat16
  python -m experiments.paper_runs --datasets cube-single-play cube-double-play \
    --agents gcbc gcivl hiql hiql-contrastive --seeds 4 --steps $steps --eval-interval $interval \
    --final-eval-episodes 200 --compute-dtype bfloat16
  # OGBench's six agents on the datasets of issue 39's table
  python -m experiments.paper_runs --datasets pointmaze-medium-navigate pointmaze-large-stitch antmaze-large-navigate \
    cube-single-play --agents gcbc gcivl gciql qrl crl hiql --seeds 4 --steps $steps --eval-interval $interval \
    --final-eval-episodes 200 --compute-dtype bfloat16
fi
if [[ $stages == *" ablations "* ]]; then
  python -m experiments.ablations --seeds 4 --steps 50000 --eval-interval 10000 --compute-dtype bfloat16
  # the inputs question and cross-trajectory positives where the paper claims its gains (100k steps)
  for d in pointmaze-medium-navigate pointmaze-large-stitch antmaze-medium-explore antmaze-large-explore; do
    python -m experiments.ablations --dataset $d --tag inputs --seeds 4 --steps 100000 --eval-interval 25000 \
      --compute-dtype bfloat16 --variants base rep_dim=64 drop-in 'drop-in rep_dim=64' cross-trajectory \
      'drop-in cross-trajectory'
  done
  python -m experiments.representations --datasets pointmaze-medium-navigate pointmaze-large-stitch \
    antmaze-medium-explore antmaze-large-explore --seeds 4 --compute-dtype bfloat16 --plots docs/plots
fi
if [[ $stages == *" report "* ]]; then
  python -m experiments.report
fi
