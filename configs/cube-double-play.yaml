# cube-double-play: OGBench's per-dataset overrides (impls/hyperparameters.sh) over each agent's defaults, and its
# evaluation protocol. GCBC runs with its defaults; GCIVL, GCIQL, QRL and CRL share
# the goal and discount overrides and differ in alpha; hiql-contrastive takes HIQL's overrides (it is HIQL on
# frozen codes). Keys are validated on load: an unknown key or goal probabilities that do not sum to 1 are errors.
dataset: cube-double-play-v0
agents:
  gcbc: {}
  gcivl:
    alpha: 10.0
  gciql:
    alpha: 1.0
  qrl:
    alpha: 0.3
  crl:
    alpha: 3.0
  hiql:
    low_alpha: 3.0
    high_alpha: 3.0
    subgoal_steps: 10
  hiql-contrastive:
    low_alpha: 3.0
    high_alpha: 3.0
    subgoal_steps: 10
eval:
  episodes_per_task: 50
  eval_interval: 100000
  report_steps: [800000, 900000, 1000000]
