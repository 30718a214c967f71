# humanoidmaze-medium-navigate: OGBench's per-dataset overrides (impls/hyperparameters.sh) over each agent's defaults, and its
# evaluation protocol. GCBC runs with its defaults; GCIVL, GCIQL, QRL and CRL share
# the goal and discount overrides and differ in alpha; hiql-contrastive takes HIQL's overrides (it is HIQL on
# frozen codes). Keys are validated on load: an unknown key or goal probabilities that do not sum to 1 are errors.
dataset: humanoidmaze-medium-navigate-v0
agents:
  gcbc: {}
  gcivl:
    discount: 0.995
    alpha: 10.0
  gciql:
    discount: 0.995
    alpha: 0.1
  qrl:
    discount: 0.995
    alpha: 0.001
  crl:
    discount: 0.995
    alpha: 0.1
  hiql:
    discount: 0.995
    low_alpha: 3.0
    high_alpha: 3.0
    subgoal_steps: 100
  hiql-contrastive:
    discount: 0.995
    low_alpha: 3.0
    high_alpha: 3.0
    subgoal_steps: 100
eval:
  episodes_per_task: 50
  eval_interval: 100000
  report_steps: [800000, 900000, 1000000]
