"""What the frozen contrastive code keeps of the state: linear and MLP probes from phi'(s).

hiql-contrastive gives its low-level actor phi'(s) instead of s (the paper's pi_l(a | phi'(s),
psi'(s_{t+k}))). For a point mass the state is its position. The ant's low-level actor also needs
its body: 13 joint and torso coordinates and 14 velocities. This script pre-trains phi', psi' on a
dataset with the run's pre-training config (agents/contrastive.py), then fits probes on the
training rows from three inputs: the code phi'(s), the raw state s, and [phi'(s), s] (what
`concat_raw_state` feeds). It reports the R^2 of each fit on the validation file's rows, for three
targets: the position (obs[:2]), the body (obs[2:]) and the action taken.

A linear probe bounds from below what a network could decode, so with `--mlp-steps N` (default
3000) each pair also gets an MLP probe (the agents' `nets.MLP`, 2 x 256 GELU; Adam, minibatches
of 1024, N steps), scored the same way. A continuous code of rep_dim (10) dimensions cannot hold
the body's 27 independent ones in any case.

Results: benchmarks/results/code_probe_<dataset>_pre<pre-training steps>_<device>.json (its
pretrain_s includes the compile).

  python -m hgr_mjx.data generate --dataset antmaze-medium-explore-v0 --episodes 100 --out runs/probe_data
  python -m benchmarks.code_probe --dataset antmaze-medium-explore --data runs/probe_data --pretrain steps=2000
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax

from benchmarks.common import print_table, write_result
from benchmarks.paper_runs import key_values
from hgr_mjx import config as task_config
from hgr_mjx import pipeline, tasks
from hgr_mjx.agents import contrastive, nets, registry
from hgr_mjx.data import locate
from hgr_mjx.data.dataset import from_npz

INPUTS = ('code', 'state', 'code+state')
MLP = dict(hidden=256, batch=1024, lr=1e-3)  # the MLP probe's settings, recorded with its results


def check_rows(x_train, y_train, x_test, y_test) -> None:
    """Inputs and targets must pair up row for row, in the fit and in the held-out set."""
    if x_train.shape[0] != y_train.shape[0] or x_test.shape[0] != y_test.shape[0]:
        raise ValueError(f'rows differ: x {x_train.shape}, y {y_train.shape}; x {x_test.shape}, y {y_test.shape}')


def held_out_r2(y_test: np.ndarray, pred: np.ndarray, train_mean: np.ndarray) -> float:
    """Mean over target dims of 1 - SSE / SST, SST about the training rows' mean."""
    sse = ((y_test - pred) ** 2).sum(0)
    sst = ((y_test - train_mean) ** 2).sum(0) + 1e-12
    return float(np.mean(1.0 - sse / sst))


def ridge_r2(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, y_test: np.ndarray,
             ridge: float = 1e-3) -> float:
    """Mean over target dims of the held-out R^2 of a ridge fit (inputs standardised, with a bias)."""
    check_rows(x_train, y_train, x_test, y_test)
    mu, sd = x_train.mean(0), x_train.std(0) + 1e-6
    a = np.concatenate([(x_train - mu) / sd, np.ones((len(x_train), 1))], 1).astype(np.float64)
    b = np.concatenate([(x_test - mu) / sd, np.ones((len(x_test), 1))], 1).astype(np.float64)
    reg = ridge * len(a) * np.eye(a.shape[1])
    reg[-1, -1] = 0.0  # the bias is not shrunk
    w = np.linalg.solve(a.T @ a + reg, a.T @ y_train.astype(np.float64))
    return held_out_r2(y_test, b @ w, y_train.mean(0))


def mlp_r2(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, y_test: np.ndarray, steps: int,
           key: jax.Array, hidden: int = MLP['hidden'], batch: int = MLP['batch'],
           lr: float = MLP['lr']) -> float:
    """Mean over target dims of the held-out R^2 of an MLP regression (2 x `hidden` GELU; inputs
    and targets standardised on the training rows; Adam on minibatches of `batch` rows)."""
    check_rows(x_train, y_train, x_test, y_test)
    mu, sd = x_train.mean(0), x_train.std(0) + 1e-6
    ymu, ysd = y_train.mean(0), y_train.std(0) + 1e-6
    xt, yt = jnp.asarray((x_train - mu) / sd, jnp.float32), jnp.asarray((y_train - ymu) / ysd, jnp.float32)
    net = nets.MLP(hidden_dims=(hidden, hidden, y_train.shape[1]))
    init_key, fit_key = jax.random.split(key)
    params = net.init(init_key, xt[:1])
    opt = optax.adam(lr)

    @jax.jit
    def fit(params, x, y, key):
        def step(carry, k):
            params, opt_state = carry
            idx = jax.random.randint(k, (min(batch, len(x)),), 0, len(x))
            grads = jax.grad(lambda p: jnp.mean((net.apply(p, x[idx]) - y[idx]) ** 2))(params)
            updates, opt_state = opt.update(grads, opt_state)
            return (optax.apply_updates(params, updates), opt_state), None
        return jax.lax.scan(step, (params, opt.init(params)), jax.random.split(key, steps))[0][0]

    params = fit(params, xt, yt, fit_key)
    pred = np.asarray(net.apply(params, jnp.asarray((x_test - mu) / sd, jnp.float32))) * ysd + ymu
    return held_out_r2(y_test, pred, y_train.mean(0))


def pretrain(key: jax.Array, spec: registry.AgentSpec, ds, chunk_steps: int = 500):
    """phi', psi' as a hiql-contrastive run with seed key `key` pre-trains them (`pipeline.init_run`),
    and the mean metrics of the last `chunk_steps` steps (pre-training steps must be a multiple)."""
    chunk = min(chunk_steps, spec.pretrain.steps)
    run = jax.jit(lambda k, d: pipeline.init_run(k, spec, d, d.obs_dim, d.action_dim, chunk))
    state, metrics = run(key, ds)
    return {k: state.params[k] for k in ('phi', 'psi')}, {k: float(v) for k, v in metrics.items()}


def codes(params, obs: np.ndarray, cfg: contrastive.Config, rows: int = 65536) -> np.ndarray:
    enc = jax.jit(lambda o: contrastive.encode(params, o, o, cfg)[0])
    return np.concatenate([np.asarray(enc(jnp.asarray(obs[i:i + rows]))) for i in range(0, len(obs), rows)])


def probe(code_train, obs_train, act_train, code_val, obs_val, act_val, ridge: float, mlp_steps: int = 0,
          seed: int = 0) -> list[dict]:
    """Ridge R^2 (`r2_*`) of every (input, target) pair, and MLP R^2 (`mlp_r2_*`) when `mlp_steps`;
    the body target only where the state has more than xy."""
    inputs = {'code': (code_train, code_val), 'state': (obs_train, obs_val),
              'code+state': (np.concatenate([code_train, obs_train], 1), np.concatenate([code_val, obs_val], 1))}
    targets = {'position': (obs_train[:, :2], obs_val[:, :2]), 'body': (obs_train[:, 2:], obs_val[:, 2:]),
               'action': (act_train, act_val)}
    if obs_train.shape[1] <= 2:
        del targets['body']
    rows = []
    for name in INPUTS:
        xt, xv = inputs[name]
        row = dict(input=name, dims=int(xt.shape[1]))
        for target, (yt, yv) in targets.items():
            row[f'r2_{target}'] = round(ridge_r2(xt, yt, xv, yv, ridge), 4)
        for target, (yt, yv) in (targets.items() if mlp_steps else ()):
            row[f'mlp_r2_{target}'] = round(mlp_r2(xt, yt, xv, yv, mlp_steps, jax.random.PRNGKey(seed)), 4)
        rows.append(row)
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--dataset', default='antmaze-medium-explore', help='task name (configs/<task>.yaml)')
    p.add_argument('--data', default=None,
                   help='directory holding <dataset>-v0.npz and -val.npz (default: where training finds them)')
    p.add_argument('--pretrain', action='append', default=[], metavar='KEY=VALUE',
                   help='pre-training override (repeatable), e.g. steps=2000 or rep_dim=64')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--max-rows', type=int, default=200_000, help='training rows the probes fit on (random subset)')
    p.add_argument('--ridge', type=float, default=1e-3, help='ridge strength per row')
    p.add_argument('--mlp-steps', type=int, default=3000,
                   help='Adam steps of the MLP probes (2 x 256 GELU) beside the ridge fits; 0: ridge only')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    spec = task_config.resolve_agent(args.dataset, 'hiql-contrastive', None, key_values(args.pretrain))
    spec_dataset = task_config.load_task_config(args.dataset)['dataset']
    recipe = tasks.dataset_recipe(spec_dataset)
    env = tasks.make_env(recipe.env_name)
    if args.data is not None:
        path = os.path.join(args.data, os.path.basename(locate.cache_path(spec_dataset)))
    else:
        path, _ = locate.find_dataset(spec_dataset, None)
    if path is None or not os.path.exists(path) or not os.path.exists(locate.val_path(path)):
        raise SystemExit(f'error: no training and validation files for {spec_dataset} (looked for {path}); '
                         f'generate them with `python -m hgr_mjx.data generate --dataset {spec_dataset}`')
    train = from_npz(path, env.observation_size, env.action_size)
    val = from_npz(locate.val_path(path), env.observation_size, env.action_size)

    t0 = time.perf_counter()
    params, metrics = pretrain(jax.random.PRNGKey(args.seed), spec, train)
    seconds = time.perf_counter() - t0
    rng = np.random.default_rng(args.seed)
    idx = np.asarray(train.valid_idx)
    idx = np.sort(rng.choice(idx, min(args.max_rows, len(idx)), replace=False))
    vidx = np.asarray(val.valid_idx)
    obs_t, act_t = np.asarray(train.observations)[idx], np.asarray(train.actions)[idx]
    obs_v, act_v = np.asarray(val.observations)[vidx], np.asarray(val.actions)[vidx]
    rows = probe(codes(params, obs_t, spec.pretrain), obs_t, act_t, codes(params, obs_v, spec.pretrain), obs_v,
                 act_v, args.ridge, args.mlp_steps, args.seed)
    extra = dict(dataset=args.dataset, train_rows=int(len(train.valid_idx)), probe_rows=int(len(idx)),
                 val_rows=int(len(vidx)), pretrain_config=dataclasses.asdict(spec.pretrain),
                 pretrain_metrics=metrics, pretrain_s=round(seconds, 1), ridge=args.ridge,
                 mlp=dict(MLP, steps=args.mlp_steps, layers=2))
    path = write_result(f'code_probe_{args.dataset}_pre{spec.pretrain.steps}', rows, extra=extra, out_dir=args.out)
    print(f'pre-training: {spec.pretrain.steps} steps in {seconds:.0f} s (compile included), '
          f'pair accuracy {metrics["rep/accuracy"]:.3f}')
    print_table(rows, list(rows[0]))
    print('wrote', path)


if __name__ == '__main__':
    main()
