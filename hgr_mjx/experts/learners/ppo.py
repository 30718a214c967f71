"""PPO in pure JAX for the locomotion experts, on any Brax-style `Env` (reset(key), step(state, a)).

Brax 0.14.2's own trainers (PPO, SAC, APG) call `jax.device_put_replicated`, which jax 0.10 and
0.11 removed, so hgr_mjx trains its experts with this one. One `iteration` is a single jitted
function: `num_envs` environments step `unroll_length` times (with `envloop`'s auto-reset; time-outs
bootstrap from the value of the last state unless `bootstrap_timeouts` is off), GAE(lambda) advantages,
then `update_epochs` passes of `num_minibatches` clipped-surrogate updates with Adam and global
gradient clipping. Observations are normalised by running statistics
kept in the state. The policy is a Gaussian with a learned state-independent log-std; the
environment receives the sample clipped to [-1, 1] and the deterministic policy is the clipped
mean; or, with `tanh_squash`, tanh of the sample and of the mean (Brax's PPO).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from hgr_mjx.experts.learners import envloop
from hgr_mjx.experts.learners.fields import setting
from hgr_mjx.experts.learners.obs_norm import ObsNorm

NAME = 'ppo'
# fields a resumed sitting's --override may not change: the saved networks' shapes and their action distribution
FIXED_ON_RESUME = ('policy_hidden', 'value_hidden', 'tanh_squash')


@dataclasses.dataclass(frozen=True)
class Config:
    num_envs: int = setting(8192, 'envs stepped side by side (an H100 steps MJX ants ~6x more per second at 8k '
                                  'envs than at 1k)')
    unroll_length: int = setting(10, 'env steps per env in one iteration\'s rollout')
    num_minibatches: int = setting(16, 'minibatches per pass over the rollout')
    update_epochs: int = setting(4, 'passes over the rollout per iteration')
    episode_length: int = setting(1000, 'steps after which an episode times out')
    learning_rate: float = setting(3e-4, 'Adam learning rate')
    discount: float = setting(0.97, 'discount factor gamma')
    gae_lambda: float = setting(0.95, 'GAE lambda')
    clip_eps: float = setting(0.3, 'clip range of the probability ratio')
    entropy_coef: float = setting(1e-2, 'weight of the entropy bonus')
    value_coef: float = setting(0.5, 'weight of the value loss')
    max_grad_norm: float = setting(1.0, 'global gradient-norm clip')
    reward_scale: float = setting(10.0, 'rewards are multiplied by this before the advantages')
    policy_hidden: tuple[int, ...] = setting((256, 256), 'hidden sizes of the policy MLP (swish)')
    value_hidden: tuple[int, ...] = setting((256, 256, 256), 'hidden sizes of the value MLP (swish)')
    bootstrap_timeouts: bool = setting(True, 'time-outs bootstrap from the value of the state reached; off: a '
                                             'time-out is terminal (OGBench\'s online-antball recipe)')
    stagger_starts: bool = setting(False, 'cut each env\'s first episode at a random length in [1, episode_length], '
                                          'so that time-outs (and the starts after them) spread over iterations '
                                          'instead of all envs resetting together')
    # True: the env receives tanh of the Gaussian sample (Brax's PPO, for which MuJoCo Playground's settings
    # are tuned) and the entropy bonus is the squashed distribution's (a one-sample estimate). That entropy
    # is bounded (at most log 2 per action dimension), so a flat reward cannot drive the std up without
    # limit, as it does with the clipped sample's Gaussian entropy. False: the sample clipped to [-1, 1].
    tanh_squash: bool = setting(False, 'the env receives tanh of the Gaussian sample, and the entropy bonus is the '
                                       'squashed distribution\'s (bounded); off: the sample clipped to [-1, 1]')

    def __post_init__(self):
        if (self.num_envs * self.unroll_length) % self.num_minibatches:
            raise ValueError(f'num_envs * unroll_length ({self.num_envs * self.unroll_length}) must be a multiple '
                             f'of num_minibatches ({self.num_minibatches})')


class _MLP(nn.Module):
    hidden: tuple[int, ...]
    out: int
    final_scale: float = 1.0

    @nn.compact
    def __call__(self, x):
        for h in self.hidden:
            x = nn.swish(nn.Dense(h)(x))
        return nn.Dense(self.out, kernel_init=nn.initializers.variance_scaling(self.final_scale, 'fan_in', 'uniform'))(x)


class Policy(nn.Module):
    hidden: tuple[int, ...]
    action_size: int

    @nn.compact
    def __call__(self, obs):
        mean = _MLP(self.hidden, self.action_size, final_scale=0.01)(obs)
        log_std = self.param('log_std', nn.initializers.zeros, (self.action_size,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


@struct.dataclass
class TrainState:
    params: Any  # {'policy', 'value'}
    opt_state: Any
    obs_norm: ObsNorm
    env_state: Any  # batched env State
    episode_t: jax.Array  # (num_envs,) steps since the env's last reset
    key: jax.Array
    env_steps: jax.Array


def _nets(cfg: Config, action_size: int):
    return Policy(cfg.policy_hidden, action_size), _MLP(cfg.value_hidden, 1)


def _optimizer(cfg: Config):
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.learning_rate))


def init(key: jax.Array, env, cfg: Config) -> TrainState:
    policy, value = _nets(cfg, env.action_size)
    k_pi, k_v, k_env, k_next = jax.random.split(key, 4)
    x = jnp.zeros((1, env.observation_size))
    params = {'policy': policy.init(k_pi, x), 'value': value.init(k_v, x)}
    env_state, episode_t = envloop.start(k_env, env, cfg.num_envs, cfg.episode_length, cfg.stagger_starts)
    return TrainState(params=params, opt_state=_optimizer(cfg).init(params), obs_norm=ObsNorm.init(env.observation_size),
                      env_state=env_state, episode_t=episode_t, key=k_next, env_steps=jnp.zeros((), jnp.int32))


def steps_per_iteration(cfg: Config) -> int:
    return cfg.num_envs * cfg.unroll_length


def resumable(state: TrainState) -> dict:
    """The TrainState fields a later sitting resumes from (`trainer`'s train_state/; new envs and key)."""
    return dict(params=state.params, opt_state=state.opt_state, obs_norm=state.obs_norm, env_steps=state.env_steps)


def resume(fresh: TrainState, saved: dict) -> TrainState:
    """`fresh` (a new train state: its envs and key) with a restored `resumable`."""
    return fresh.replace(**saved)


def policy_checkpoint(params, obs_norm: ObsNorm) -> dict:
    """What a saved expert's policy/ holds: the policy network and the observation statistics."""
    return dict(policy=params['policy'], obs_norm=obs_norm)


def policy_of(state: TrainState) -> dict:
    """The `policy_checkpoint` of a train state."""
    return policy_checkpoint(state.params, state.obs_norm)


def policy_like(cfg: Config, obs_size: int, action_size: int) -> dict:
    """A `policy_checkpoint` of the right shapes, to restore one into."""
    policy = _nets(cfg, action_size)[0]
    return policy_checkpoint(dict(policy=policy.init(jax.random.PRNGKey(0), jnp.zeros((1, obs_size)))),
                             ObsNorm.init(obs_size))


def act(checkpoint: dict, obs: jax.Array, cfg: Config, action_size: int) -> jax.Array:
    """The deterministic action of a `policy_checkpoint`."""
    return deterministic_action(dict(policy=checkpoint['policy']), checkpoint['obs_norm'], obs, cfg, action_size)


def _log_prob(mean, log_std, a):
    return jnp.sum(-0.5 * ((a - mean) / jnp.exp(log_std)) ** 2 - log_std - 0.5 * jnp.log(2 * jnp.pi), -1)


def squash(u: jax.Array, cfg: Config) -> jax.Array:
    """The env's action in [-1, 1] for a Gaussian sample (or mean) u: tanh(u) or u clipped."""
    return jnp.tanh(u) if cfg.tanh_squash else jnp.clip(u, -1.0, 1.0)


def entropy(mean: jax.Array, log_std: jax.Array, key: jax.Array, cfg: Config) -> jax.Array:
    """The entropy bonus per state: the Gaussian's; with tanh_squash, that of tanh(u), u ~ N(mean, std):
    H(u) + E[log |d tanh(u)/du|], the expectation estimated by one reparameterised sample (Brax's)."""
    h = jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e), -1)
    if not cfg.tanh_squash:
        return h
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    return h + jnp.sum(2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u)), -1)  # log(1 - tanh(u)^2), stably


def deterministic_action(params, obs_norm: ObsNorm, obs: jax.Array, cfg: Config, action_size: int) -> jax.Array:
    """The expert's action: the policy's mean, squashed (`squash`)."""
    mean, _ = _nets(cfg, action_size)[0].apply(params['policy'], obs_norm(obs))
    return squash(mean, cfg)


def iteration(state: TrainState, env, cfg: Config) -> tuple[TrainState, dict]:
    """One PPO iteration: a rollout of unroll_length x num_envs steps, then the updates."""
    policy, value = _nets(cfg, env.action_size)
    chex.assert_shape(state.episode_t, (cfg.num_envs,))

    key, k_roll, k_perm, k_reset = jax.random.split(state.key, 4)
    fresh = jax.vmap(env.reset)(jax.random.split(k_reset, cfg.num_envs))

    def env_step(carry, _):
        s, t, key = carry
        key, k_act = jax.random.split(key)
        obs = state.obs_norm(s.obs)
        mean, log_std = policy.apply(state.params['policy'], obs)
        a = mean + jnp.exp(log_std) * jax.random.normal(k_act, mean.shape)
        out = envloop.step(env, s, t, squash(a, cfg), fresh, cfg.episode_length)  # a stays unsquashed: its
        # log-prob is the Gaussian's; time-outs bootstrap from the value of the state reached (unless terminal)
        nxt = out.reached
        v_last = value.apply(state.params['value'], state.obs_norm(nxt.obs))[..., 0]
        reward = cfg.reward_scale * nxt.reward + cfg.discount * v_last * (out.truncated & cfg.bootstrap_timeouts)
        ended = out.terminated | out.truncated
        step = dict(obs=s.obs, action=a, log_prob=_log_prob(mean, log_std, a), reward=reward,
                    done=ended.astype(jnp.float32), env_reward=nxt.reward, metrics=nxt.metrics)
        return (out.after, out.episode_t, key), step

    (env_state, episode_t, _), traj = jax.lax.scan(env_step, (state.env_state, state.episode_t, k_roll), None,
                                                    length=cfg.unroll_length)
    obs_norm = state.obs_norm.update(traj['obs'].reshape(-1, traj['obs'].shape[-1]))

    values = value.apply(state.params['value'], state.obs_norm(traj['obs']))[..., 0]  # (T, N)
    last_v = value.apply(state.params['value'], state.obs_norm(env_state.obs))[..., 0]

    def gae(carry, x):
        adv_next, v_next = carry
        r, d, v = x
        delta = r + cfg.discount * v_next * (1 - d) - v
        adv = delta + cfg.discount * cfg.gae_lambda * (1 - d) * adv_next
        return (adv, v), adv

    _, adv = jax.lax.scan(gae, (jnp.zeros_like(last_v), last_v), (traj['reward'], traj['done'], values), reverse=True)
    returns = adv + values
    flat = dict(obs=state.obs_norm(traj['obs']), action=traj['action'], log_prob=traj['log_prob'], adv=adv,
                ret=returns)
    flat = jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), flat)
    n = flat['adv'].shape[0]

    def loss_fn(params, mb, k):
        mean, log_std = policy.apply(params['policy'], mb['obs'])
        ratio = jnp.exp(_log_prob(mean, log_std, mb['action']) - mb['log_prob'])
        a = (mb['adv'] - mb['adv'].mean()) / (mb['adv'].std() + 1e-8)
        pg = -jnp.minimum(ratio * a, jnp.clip(ratio, 1 - cfg.clip_eps, 1 + cfg.clip_eps) * a).mean()
        v = value.apply(params['value'], mb['obs'])[..., 0]
        v_loss = 0.5 * jnp.mean((v - mb['ret']) ** 2)
        ent = entropy(mean, log_std, k, cfg).mean()
        return pg + cfg.value_coef * v_loss - cfg.entropy_coef * ent, dict(policy_loss=pg, value_loss=v_loss,
                                                                            entropy=ent)

    opt = _optimizer(cfg)

    def epoch(carry, k):
        params, opt_state = carry
        perm = jax.random.permutation(k, n).reshape(cfg.num_minibatches, -1)
        k_ent = jax.random.split(jax.random.fold_in(k, 1), cfg.num_minibatches)  # used by tanh_squash only

        def minibatch(c, x):
            (p, o), (idx, ke) = c, x
            grads, m = jax.grad(loss_fn, has_aux=True)(p, jax.tree_util.tree_map(lambda y: y[idx], flat), ke)
            updates, o = opt.update(grads, o, p)
            return (optax.apply_updates(p, updates), o), m

        return jax.lax.scan(minibatch, (params, opt_state), (perm, k_ent))

    (params, opt_state), losses = jax.lax.scan(epoch, (state.params, state.opt_state),
                                               jax.random.split(k_perm, cfg.update_epochs))
    metrics = {k: v.mean() for k, v in losses.items()}
    metrics['reward_per_step'] = traj['env_reward'].mean()
    metrics.update(envloop.env_metrics(traj['metrics']))
    new = state.replace(params=params, opt_state=opt_state, obs_norm=obs_norm, env_state=env_state,
                        episode_t=episode_t, key=key,
                        env_steps=state.env_steps + cfg.num_envs * cfg.unroll_length)
    return new, metrics
