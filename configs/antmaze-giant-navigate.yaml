# antmaze-giant-navigate: OGBench's per-dataset overrides (impls/hyperparameters.sh) over each agent's defaults, and its
# evaluation protocol. GCBC runs with its defaults; GCIVL, GCIQL, QRL and CRL share
# the goal and discount overrides and differ in alpha; hiql-contrastive takes HIQL's overrides (it is HIQL on
# frozen codes). Keys are validated on load: an unknown key or goal probabilities that do not sum to 1 are errors.
dataset: antmaze-giant-navigate-v0
agents:
  gcbc: {}
  gcivl:
    discount: 0.995
    alpha: 10.0
  gciql:
    discount: 0.995
    alpha: 0.3
  qrl:
    discount: 0.995
    alpha: 0.003
  crl:
    discount: 0.995
    alpha: 0.1
  hiql:
    discount: 0.995
    low_alpha: 3.0
    high_alpha: 3.0
  hiql-contrastive:
    discount: 0.995
    low_alpha: 3.0
    high_alpha: 3.0
eval:
  episodes_per_task: 50
  eval_interval: 100000
  report_steps: [800000, 900000, 1000000]
