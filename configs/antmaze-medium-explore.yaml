# antmaze-medium-explore: OGBench's per-dataset overrides (impls/hyperparameters.sh) over each agent's defaults, and its
# evaluation protocol. GCBC runs with its defaults; GCIVL, GCIQL, QRL and CRL share
# the goal and discount overrides and differ in alpha; hiql-contrastive takes HIQL's overrides (it is HIQL on
# frozen codes). Keys are validated on load: an unknown key or goal probabilities that do not sum to 1 are errors.
dataset: antmaze-medium-explore-v0
agents:
  gcbc: {}
  gcivl:
    actor_p_randomgoal: 1.0
    actor_p_trajgoal: 0.0
    alpha: 10.0
  gciql:
    actor_p_randomgoal: 1.0
    actor_p_trajgoal: 0.0
    alpha: 0.01
  qrl:
    actor_p_randomgoal: 1.0
    actor_p_trajgoal: 0.0
    alpha: 0.001
  crl:
    actor_p_randomgoal: 1.0
    actor_p_trajgoal: 0.0
    alpha: 0.003
  hiql:
    actor_p_randomgoal: 1.0
    actor_p_trajgoal: 0.0
    low_alpha: 10.0
    high_alpha: 10.0
  hiql-contrastive:
    actor_p_randomgoal: 1.0
    actor_p_trajgoal: 0.0
    low_alpha: 10.0
    high_alpha: 10.0
eval:
  episodes_per_task: 50
  eval_interval: 100000
  report_steps: [800000, 900000, 1000000]
