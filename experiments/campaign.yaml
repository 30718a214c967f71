# The paper's table as one GPU campaign (experiments/campaign.py; issue "Measure the paper's table").
#
# `defaults` is the protocol of every cell; a cell may set any of its keys itself. A cell is a dataset
# (configs/<task>.yaml), an agent, its variants (names of experiments/ablations.py VARIANTS, trained as
# one vmapped group; none: the agent's defaults) and the protocol. It is done when a paper record in
# benchmarks/results/ (or --out) has the same dataset, agent, variant, protocol and agent config.
# Cells run in this order; a dataset stays loaded while consecutive cells use it.
# `waits_for` says why a cell may not run yet (it is listed, never run); `requires` names a file of the
# repository without which it waits. A command cell runs `python -m <command> --out DIR` and keeps its
# record as <result>_<device>.json; it is done when such a record has the same command.
defaults:
  seeds: 4
  steps: 100000
  eval_interval: 50000
  eval_episodes: 50
  final_eval_episodes: 200
  compute_dtype: bfloat16
  matmul_precision: default
  base_seed: 0

cells:
  # 1. the restructured code against the recorded HIQL 87.1 ± 1.6 (float32 activations, bf16 matmuls,
  #    as that record), which it must meet within the seed spread
  - {stage: 1, dataset: pointmaze-medium-navigate, agent: hiql, compute_dtype: float32,
     matmul_precision: BF16_BF16_F32}

  # 2. the method's two readings and cross-trajectory positives where the paper claims its gains
  #    (the literal base is recorded already); on the ant mazes the drop-in pair comes first on both
  #    datasets, since the default reading is chosen from it, then the other variants. The pairs
  #    made drop-in the default (docs/deviations.md): the method's rows below are its plain cells under
  #    it, done by the drop-in records where those exist (a record is judged by its config)
  - {stage: 2, dataset: pointmaze-large-stitch, agent: hiql-contrastive, variants: [drop-in, drop-in cross-trajectory]}
  - {stage: 2, dataset: pointmaze-large-stitch, agent: hiql-contrastive, variants: [literal cross-trajectory]}
  - {stage: 2, dataset: pointmaze-large-stitch, agent: hiql-contrastive, variants: [drop-in rep_dim=64]}
  - {stage: 2, dataset: antmaze-medium-explore, agent: hiql-contrastive, variants: [drop-in, drop-in cross-trajectory]}
  - {stage: 2, dataset: antmaze-large-explore, agent: hiql-contrastive, variants: [drop-in, drop-in cross-trajectory]}
  - {stage: 2, dataset: antmaze-medium-explore, agent: hiql-contrastive, variants: [literal cross-trajectory]}
  - {stage: 2, dataset: antmaze-large-explore, agent: hiql-contrastive, variants: [literal cross-trajectory]}
  - {stage: 2, dataset: antmaze-medium-explore, agent: hiql-contrastive, variants: [drop-in rep_dim=64]}
  - {stage: 2, dataset: antmaze-large-explore, agent: hiql-contrastive, variants: [drop-in rep_dim=64]}
  - {stage: 2, dataset: pointmaze-medium-navigate, agent: hiql-contrastive}
  - {stage: 2, dataset: pointmaze-large-stitch, agent: hiql-contrastive}
  - {stage: 2, dataset: antmaze-medium-explore, agent: hiql-contrastive}
  - {stage: 2, dataset: antmaze-large-explore, agent: hiql-contrastive}

  # 3. cube (its physics replay-tested over whole plans, tests/test_cube_replay.py): evaluation
  #    dominates these cells, so no final episodes (the record's run_config says 0). No cube run is
  #    recorded, so a short probe of the env's speed at the evaluation's batch comes first: the
  #    estimates of the cells after it (their episodes, the datasets' generation) are priced with it.
  #    The first probe (env_throughput_cube_probe, OGBench's solver limits in MJX: 184 / 91 env
  #    steps/s on an H200) prices nothing since MJX's solver caps (docs/physics.md, "Cube"); the caps
  #    probe (68 / 108 contact slots, the arm capsules out): 1,918 / 714 env steps/s on an H200
  - {stage: 3, command: benchmarks.env_throughput --mazes --cube-types single double --cube-batches 1024 --steps 20 --repeats 1,
     result: env_throughput_cube_caps_probe, estimate_s: 600}
  - {stage: 3, dataset: cube-single-play, agent: gcbc, final_eval_episodes: 0}
  - {stage: 3, dataset: cube-single-play, agent: hiql, final_eval_episodes: 0}
  - {stage: 3, dataset: cube-single-play, agent: hiql-contrastive, final_eval_episodes: 0}
  - {stage: 3, dataset: cube-double-play, agent: gcbc, final_eval_episodes: 0}
  - {stage: 3, dataset: cube-double-play, agent: hiql, final_eval_episodes: 0}
  - {stage: 3, dataset: cube-double-play, agent: hiql-contrastive, final_eval_episodes: 0}
  # issue 52's speed at the evaluation's batch and at 8k, one cell per env (both at once, 100-step
  # rollouts, held an H200 past 1,000 s without finishing: 4 compiles of 150-200 s, then 8k lanes' timing)
  - {stage: 3, command: benchmarks.env_throughput --mazes --cube-types single --cube-batches 1024 8192 --steps 20 --repeats 1,
     result: env_throughput_cube_single, estimate_s: 700}
  - {stage: 3, command: benchmarks.env_throughput --mazes --cube-types double --cube-batches 1024 8192 --steps 20 --repeats 1,
     result: env_throughput_cube_double, estimate_s: 1100}

  # 4. antsoccer, on the data of the project's own experts (the record keeps their quality); evaluation
  #    dominates, so no final episodes
  - {stage: 4, dataset: antsoccer-arena-stitch, agent: gcbc, final_eval_episodes: 0}
  - {stage: 4, dataset: antsoccer-arena-stitch, agent: hiql, final_eval_episodes: 0}
  - {stage: 4, dataset: antsoccer-arena-stitch, agent: hiql-contrastive, final_eval_episodes: 0}
  - {stage: 4, dataset: antsoccer-medium-navigate, agent: gcbc, final_eval_episodes: 0}
  - {stage: 4, dataset: antsoccer-medium-navigate, agent: hiql, final_eval_episodes: 0}
  - {stage: 4, dataset: antsoccer-medium-navigate, agent: hiql-contrastive, final_eval_episodes: 0}

  # 5. the six-agent table
  - {stage: 5, dataset: pointmaze-medium-navigate, agent: gcivl}
  - {stage: 5, dataset: pointmaze-large-stitch, agent: gcivl}
  - {stage: 5, dataset: pointmaze-large-stitch, agent: gciql}
  - {stage: 5, dataset: pointmaze-large-stitch, agent: qrl}
  - {stage: 5, dataset: pointmaze-large-stitch, agent: crl}
  - {stage: 5, dataset: antmaze-large-navigate, agent: gcivl}
  - {stage: 5, dataset: antmaze-large-navigate, agent: gciql}
  - {stage: 5, dataset: antmaze-large-navigate, agent: qrl}
  - {stage: 5, dataset: antmaze-large-navigate, agent: crl}
  - {stage: 5, dataset: antmaze-large-navigate, agent: gcbc}
  - {stage: 5, command: benchmarks.train_throughput --agents hiql qrl --seeds 4 --obs-dim 29 --act-dim 8
       --compute-dtype bfloat16 --repeats 2, result: train_throughput_qrl, estimate_s: 240}
  - {stage: 5, dataset: cube-single-play, agent: gcivl, final_eval_episodes: 0}
  - {stage: 5, dataset: cube-double-play, agent: gcivl, final_eval_episodes: 0}
  - {stage: 5, dataset: antsoccer-arena-stitch, agent: gcivl, final_eval_episodes: 0}
  - {stage: 5, dataset: antsoccer-medium-navigate, agent: gcivl, final_eval_episodes: 0}

  # 6. humanoidmaze, once a humanoid expert meets its bar and is shipped (issue 55)
  - {stage: 6, dataset: humanoidmaze-medium-navigate, agent: gcbc, final_eval_episodes: 0,
     requires: &humanoid hgr_mjx/experts/humanoid/expert.json}
  - {stage: 6, dataset: humanoidmaze-medium-navigate, agent: gcivl, final_eval_episodes: 0, requires: *humanoid}
  - {stage: 6, dataset: humanoidmaze-medium-navigate, agent: hiql, final_eval_episodes: 0, requires: *humanoid}
  - {stage: 6, dataset: humanoidmaze-medium-navigate, agent: hiql-contrastive, final_eval_episodes: 0, requires: *humanoid}
  - {stage: 6, dataset: humanoidmaze-giant-stitch, agent: gcbc, final_eval_episodes: 0, requires: *humanoid}
  - {stage: 6, dataset: humanoidmaze-giant-stitch, agent: gcivl, final_eval_episodes: 0, requires: *humanoid}
  - {stage: 6, dataset: humanoidmaze-giant-stitch, agent: hiql, final_eval_episodes: 0, requires: *humanoid}
  - {stage: 6, dataset: humanoidmaze-giant-stitch, agent: hiql-contrastive, final_eval_episodes: 0, requires: *humanoid}
