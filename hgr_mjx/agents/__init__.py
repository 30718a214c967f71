"""Agents as pure functions, one per file, named in `registry.py`.

The agent contract (every module in `registry.MODULES`):
  Config                                          frozen dataclass, OGBench's defaults, every field commented
  init(key, obs_dim, act_dim, cfg[, pretrained])  -> AgentState
  sample_batch(key, data, hparams, cfg)           -> batch (traced values, e.g. gamma, come from hparams)
  update(state, batch, cfg)                       -> (state, metrics)
  act(params, obs, goal, key, temperature, cfg)   -> actions in [-1, 1]
and, where an agent pre-trains:
  pretraining(cfg)                  -> (module, config) of a pre-training run before `init` (`pretrained`)
and, where sampling needs tables built from the dataset once per run (data = ds without it):
  prepare(ds, cfg)                  -> data, what sample_batch reads
and, where it learns how near goals are (`hgr_mjx/diagnostics.py` reads them):
  scores(params, obs, goals, cfg)   -> {name: (N,) score}, larger = nearer, for N (state, goal) pairs
Each term of a method's objective is a named loss function in its file.
"""
