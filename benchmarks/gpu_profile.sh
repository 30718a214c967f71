#!/usr/bin/env bash
# One short device call: where HIQL's step time goes (profiler trace summed by kernel and binned by
# kernel duration), at 4 and 1 seeds, in bfloat16 (what the runs use) and then float32.
#   run: bash benchmarks/gpu_profile.sh   (carry .whl and .git_rev; DTYPES="bfloat16" for one dtype)
# DUMP_HLO=1: the first profile's optimised program too, as $OUT/hlo_profile.txt.gz; its fusion names
# are the profile's kernel names. TOP: kernels listed (60). FLAGS: XLA flags for every profile (e.g.
# --xla_gpu_command_buffer_scheduling_mode=CONCURRENT; then wall time per step can fall below the
# kernels' summed device time, where they overlap).
flags=${DUMP_HLO:+--xla_dump_to=/tmp/hlo_profile --xla_dump_hlo_as_text}
set -uo pipefail
source benchmarks/device_setup.sh
for dtype in ${DTYPES:-bfloat16 float32}; do
  for s in ${SEEDS:-4 1}; do
    XLA_FLAGS="${FLAGS:-} ${flags:-}" timeout ${T_PROF:-90} python3 -m benchmarks.step_profile --agent hiql --seeds $s --scan-steps 100 --top ${TOP:-60} \
      --compute-dtype $dtype --out "$OUT/profile" 2>&1 | quiet | tee -a "$OUT/profile.log"
    [[ -n "${flags:-}" ]] && pack_hlo /tmp/hlo_profile hlo_profile
    flags=
  done
done
