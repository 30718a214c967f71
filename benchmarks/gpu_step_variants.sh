#!/usr/bin/env bash
# One short device call: a 4-seed bfloat16 training step (benchmarks/train_throughput.py, 500-step
# scans) under each variant, one process each, so that XLA flags can differ; a flag this XLA does
# not know fails its own row only. A variant is NAME=TRAIN_THROUGHPUT_ARGS@XLA_FLAGS.
#   run: bash benchmarks/gpu_step_variants.sh   (carry .whl and .git_rev)
# AGENTS (hiql) and VARIANTS override the defaults; T_VARIANT caps each process (90 s).
# DUMP_HLO=1 also writes the first variant's optimised GPU program as $OUT/hlo_<variant>.txt.gz.
set -uo pipefail
source benchmarks/device_setup.sh
default_variants=(
  "metrics-mean=--metrics mean@"
  "metrics-last=--metrics last@"
  "flat-adam=--optimizer flat-adam@"
  "triton-gemm-any=@--xla_gpu_triton_gemm_any=true"
  "cublaslt=@--xla_gpu_enable_cublaslt=true"
  "block-level-rewriter=@--xla_gpu_experimental_enable_fusion_block_level_rewriter=true"
  "no-command-buffer=@--xla_gpu_enable_command_buffer="
  "concurrent=@--xla_gpu_command_buffer_scheduling_mode=CONCURRENT"
  "while-concurrent=@--xla_gpu_enable_command_buffer=+WHILE,+CONDITIONAL --xla_gpu_command_buffer_scheduling_mode=CONCURRENT"
)
if [[ -n "${VARIANTS:-}" ]]; then IFS=';' read -ra variants <<< "$VARIANTS"; else variants=("${default_variants[@]}"); fi
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
first=1
for v in "${variants[@]}"; do
  name=${v%%=*} rest=${v#*=}
  args=${rest%%@*} flags=${rest#*@}
  (( first && ${DUMP_HLO:-0} )) && flags="$flags --xla_dump_to=/tmp/hlo_dump --xla_dump_hlo_as_text" dumped=$name
  first=0
  echo "== $name: $args ${flags:+XLA_FLAGS=$flags}" | tee -a "$OUT/variants.log"
  XLA_FLAGS="$flags" timeout ${T_VARIANT:-90} python3 -m benchmarks.train_throughput --agents ${AGENTS:-hiql} --seeds 4 \
    --scan-steps 500 --repeats 2 --compute-dtype bfloat16 $args --out "$OUT/variants/$name" 2>&1 | quiet \
    | grep --line-buffered "^{\|Error\|error:\|Unknown" | tee -a "$OUT/variants.log"
done
[[ -n "${dumped:-}" ]] && pack_hlo /tmp/hlo_dump "hlo_$dumped"
python3 - "$OUT/variants" <<'PY'
import glob, json, os, sys
print(f"{'variant':24s} {'agent':6s} {'steps/s':>8s} {'min/1M':>7s} {'compile':>8s} {'kernels':>7s} {'chain':>5s}")
for f in sorted(glob.glob(sys.argv[1] + '/*/*.json')):
    for r in json.load(open(f))['rows']:
        print(f"{os.path.basename(os.path.dirname(f)):24s} {r['agent']:6s} {r['steps_per_s']:8.1f} "
              f"{r['minutes_per_1m_steps']:7.2f} {r['compile_s']:8.1f} {r['kernels']:7d} {r.get('critical_path', -1):5d}")
PY
