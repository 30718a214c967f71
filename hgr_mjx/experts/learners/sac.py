"""Soft actor-critic in pure JAX for the locomotion experts, on any Brax-style `Env`, with a replay buffer on
the device: OGBench's SAC (`impls/agents/sac.py`, `data_gen_scripts/main_sac.py`), which trained its
humanoid expert, with its environment stepped `num_envs` at a time.

One `iteration` is a single jitted function of `unroll_length` rounds. In a round the `num_envs` envs
take one step (`envloop`'s auto-reset; uniform random actions in [-1, 1] until `seed_steps` env steps
have been taken, the tanh-Gaussian policy's samples after), their transitions go into the replay
buffer (a ring of `replay_size`), and then, once it holds `seed_steps` transitions, `updates_per_step`
gradient updates each draw `batch_size` transitions uniformly from it. OGBench steps one env and updates
once every `steps_per_update` steps (1 for the ant, 4 for the humanoid); here `updates_per_step` =
`num_envs / steps_per_update` keeps that ratio of updates to env steps, so only the order differs (a
round's steps are taken with the same policy; see docs/deviations.md).

An update (one Adam step on the sum of the three losses, each reaching only its own network):
  * critic_loss: mean over the batch and both Q heads of (Q(s, a) - y)^2,
    y = R + d (Q'(s', a') - alpha log pi(a'|s')), a' ~ pi(s'), Q' the target critic (the min of its
    two heads, or their mean with `q_aggregate='mean'`). With `n_step` = 1 (OGBench's), R = r and
    d = gamma m, m = 0 at a termination and 1 at a time-out (time-outs bootstrap, OGBench's
    `terminate_at_end=0`). With n > 1, R = sum_k gamma^k r_k over the next n transitions of the same env,
    cut after the one that ends its episode and at the newest in the replay; s' is the last one's next
    observation and d = gamma^(its count) m of the last (the entropy bonus of the steps between is left out);
  * actor_loss: mean (alpha log pi(a|s) - Q(s, a)), a ~ pi(s) reparameterised, Q aggregated as above;
  * temperature_loss: alpha (H - target entropy), H the batch's entropy estimate -mean log pi, held fixed;
then the target critic moves towards the critic by `tau`. The deterministic policy is tanh of the mean.
Observations are not normalised (OGBench's are not); with `normalize_obs` both networks see them through a
running mean and std (`obs_norm.ObsNorm`, updated with every round's observations), which the saved policy
keeps.

The replay is part of what `resumable` saves (observations and actions in bfloat16, about 0.3 GB for the
humanoid's 1M transitions), so a resumed sitting goes on from the replay it had, not an empty one.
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

NAME = 'sac'
# fields a resumed sitting's --override may not change: the saved networks' and replay's shapes, the replay's
# layout (n-step returns read env e's next transition num_envs slots on) and whether a normaliser is saved
FIXED_ON_RESUME = ('actor_hidden', 'critic_hidden', 'critic_layer_norm', 'replay_size', 'num_envs', 'normalize_obs')


@dataclasses.dataclass(frozen=True)
class Config:
    num_envs: int = setting(128, 'envs stepped side by side (OGBench steps one)')
    unroll_length: int = setting(32, 'rounds (one batched env step and its updates) per jitted iteration')
    updates_per_step: int = setting(128, 'gradient updates per round: num_envs / OGBench\'s env steps per update '
                                         '(1; the humanoid\'s 4)')
    batch_size: int = setting(256, 'transitions per update (OGBench: 256)')
    episode_length: int = setting(1000, 'steps after which an episode times out (OGBench\'s online envs: 1000)')
    learning_rate: float = setting(1e-4, 'Adam learning rate of all three networks (OGBench: 1e-4)')
    discount: float = setting(0.99, 'discount factor gamma (OGBench: 0.99)')
    tau: float = setting(0.005, 'rate at which the target critic follows the critic (OGBench: 0.005)')
    target_entropy_scale: float = setting(0.5, 'target entropy = -scale * action size (OGBench: 0.5)')
    log_std_min: float = setting(-5.0, 'lower clip of the actor\'s log std (OGBench: -5)')
    log_std_max: float = setting(2.0, 'upper clip of the actor\'s log std (OGBench: 2)')
    actor_final_scale: float = setting(0.01, 'init scale of the actor\'s output layers (OGBench: 0.01)')
    replay_size: int = setting(1_000_000, 'transitions the replay ring holds (OGBench: 1M)')
    seed_steps: int = setting(10_000, 'env steps of uniform random actions, and transitions in the replay before '
                                      'updates start (OGBench: 10K)')
    reward_scale: float = setting(1.0, 'rewards are multiplied by this in the critic\'s target (OGBench: 1)')
    actor_hidden: tuple[int, ...] = setting((256, 256), 'hidden sizes of the actor MLP, GELU (OGBench: 256 256)')
    critic_hidden: tuple[int, ...] = setting((256, 256), 'hidden sizes of each of the two Q MLPs, GELU (OGBench: '
                                                         '256 256; the humanoid\'s 1024 x 3)')
    critic_layer_norm: bool = setting(False, 'LayerNorm after each hidden activation of the critics (OGBench: off; '
                                             'the humanoid\'s and antball\'s on)')
    q_aggregate: str = setting('min', '"min" or "mean" of the two Q heads (OGBench: min; the humanoid\'s mean)')
    stagger_starts: bool = setting(False, 'cut each env\'s first episode at a random length in [1, episode_length] '
                                          '(as PPO\'s)')
    n_step: int = setting(1, 'transitions of one env summed in the critic\'s target, cut at an episode\'s end '
                             '(OGBench: 1); above 1, replay_size must be a multiple of num_envs')
    normalize_obs: bool = setting(False, 'both networks see observations through a running mean and std '
                                         '(OGBench: off)')

    def __post_init__(self):
        if self.q_aggregate not in ('min', 'mean'):
            raise ValueError(f"q_aggregate must be 'min' or 'mean', got {self.q_aggregate!r}")
        if self.replay_size < self.num_envs or self.seed_steps > self.replay_size:
            raise ValueError(f'replay_size ({self.replay_size}) must hold a round of num_envs ({self.num_envs}) '
                             f'transitions and the seed_steps ({self.seed_steps})')
        if min(self.num_envs, self.unroll_length, self.batch_size, self.n_step) < 1 or self.updates_per_step < 0:
            raise ValueError('num_envs, unroll_length, batch_size and n_step must be >= 1 and updates_per_step >= 0')
        if self.n_step > 1 and self.replay_size % self.num_envs:
            raise ValueError(f'n_step {self.n_step} needs replay_size ({self.replay_size}) to be a multiple of '
                             f'num_envs ({self.num_envs}): an env\'s next transition is num_envs slots on')


def _dense(size: int, scale: float = 1.0) -> nn.Dense:
    return nn.Dense(size, kernel_init=nn.initializers.variance_scaling(scale, 'fan_avg', 'uniform'))


class _MLP(nn.Module):
    hidden: tuple[int, ...]
    layer_norm: bool = False

    @nn.compact
    def __call__(self, x):
        for h in self.hidden:
            x = nn.gelu(_dense(h)(x))
            if self.layer_norm:
                x = nn.LayerNorm()(x)
        return x


class Actor(nn.Module):
    """obs -> (mean, log std) of the Gaussian that tanh squashes; the log std depends on the state."""
    hidden: tuple[int, ...]
    action_size: int
    final_scale: float = 0.01
    log_std_min: float = -5.0
    log_std_max: float = 2.0

    @nn.compact
    def __call__(self, obs):
        x = _MLP(self.hidden)(obs)
        mean = _dense(self.action_size, self.final_scale)(x)
        log_std = jnp.clip(_dense(self.action_size, self.final_scale)(x), self.log_std_min, self.log_std_max)
        return mean, log_std


class Critic(nn.Module):
    """(obs, action) -> (2, ...) Q values of two independently initialised heads."""
    hidden: tuple[int, ...]
    layer_norm: bool = False

    @nn.compact
    def __call__(self, obs, action):
        twin = nn.vmap(_QHead, variable_axes={'params': 0}, split_rngs={'params': True}, in_axes=None,
                       out_axes=0, axis_size=2)
        return twin(self.hidden, self.layer_norm)(jnp.concatenate([obs, action], -1))


class _QHead(nn.Module):
    hidden: tuple[int, ...]
    layer_norm: bool

    @nn.compact
    def __call__(self, x):
        return _dense(1)(_MLP(self.hidden, self.layer_norm)(x))[..., 0]


@struct.dataclass
class Replay:
    obs: jax.Array  # (R, obs_size)
    action: jax.Array  # (R, action_size), in [-1, 1] (what the env received)
    reward: jax.Array  # (R,)
    next_obs: jax.Array  # (R, obs_size): the observation reached, before any reset
    mask: jax.Array  # (R,): 0 where the step terminated the episode, else 1
    ended: jax.Array  # (R,): 1 where the step ended the episode (a termination or a time-out), else 0
    insert_at: jax.Array  # () int32: the next slot written
    size: jax.Array  # () int32: the slots filled


@struct.dataclass
class TrainState:
    params: Any  # {'actor', 'critic', 'target_critic', 'log_alpha'}
    opt_state: Any
    replay: Replay
    obs_norm: ObsNorm | None  # None unless cfg.normalize_obs
    env_state: Any  # batched env State
    episode_t: jax.Array  # (num_envs,) steps since the env's last reset
    key: jax.Array
    env_steps: jax.Array


def _nets(cfg: Config, action_size: int) -> tuple[Actor, Critic]:
    return (Actor(cfg.actor_hidden, action_size, cfg.actor_final_scale, cfg.log_std_min, cfg.log_std_max),
            Critic(cfg.critic_hidden, cfg.critic_layer_norm))


def steps_per_iteration(cfg: Config) -> int:
    return cfg.num_envs * cfg.unroll_length


COMPACT = jnp.bfloat16  # the saved replay's observations and actions


def resumable(state: TrainState) -> dict:
    """The TrainState fields a later sitting resumes from (`trainer`'s train_state/): the networks, the
    optimiser, the normaliser, the step count and the replay, its observations and actions in `COMPACT`
    (bfloat16: 3 significant digits) and its flags in uint8."""
    r = state.replay
    replay = dict(obs=r.obs.astype(COMPACT), action=r.action.astype(COMPACT), reward=r.reward,
                  next_obs=r.next_obs.astype(COMPACT), mask=r.mask.astype(jnp.uint8), ended=r.ended.astype(jnp.uint8),
                  insert_at=r.insert_at, size=r.size)
    return dict(params=state.params, opt_state=state.opt_state, obs_norm=state.obs_norm, env_steps=state.env_steps,
                replay=replay)


def resume(fresh: TrainState, saved: dict) -> TrainState:
    """`fresh` (a new train state: its envs and key) with a restored `resumable`; the replay back in float32."""
    r = saved['replay']
    replay = Replay(**{k: v if k in ('insert_at', 'size') else jnp.asarray(v, jnp.float32) for k, v in r.items()})
    return fresh.replace(**dict(saved, replay=replay))


def policy_checkpoint(params, obs_norm: ObsNorm | None = None) -> dict:
    """What a saved expert's policy/ holds: the actor network, and the normaliser where there is one."""
    return dict(actor=params['actor']) if obs_norm is None else dict(actor=params['actor'], obs_norm=obs_norm)


def policy_of(state: TrainState) -> dict:
    """The `policy_checkpoint` of a train state."""
    return policy_checkpoint(state.params, state.obs_norm)


def policy_like(cfg: Config, obs_size: int, action_size: int) -> dict:
    """A `policy_checkpoint` of the right shapes, to restore one into."""
    actor = _nets(cfg, action_size)[0].init(jax.random.PRNGKey(0), jnp.zeros((1, obs_size)))
    return policy_checkpoint(dict(actor=actor), ObsNorm.init(obs_size) if cfg.normalize_obs else None)


def act(checkpoint: dict, obs: jax.Array, cfg: Config, action_size: int) -> jax.Array:
    """The deterministic action of a `policy_checkpoint`."""
    return deterministic_action(checkpoint['actor'], _normalized(checkpoint.get('obs_norm'), obs), cfg, action_size)


def _normalized(obs_norm: ObsNorm | None, obs: jax.Array) -> jax.Array:
    return obs if obs_norm is None else obs_norm(obs)


def empty_replay(cfg: Config, obs_size: int, action_size: int) -> Replay:
    n = cfg.replay_size
    return Replay(jnp.zeros((n, obs_size)), jnp.zeros((n, action_size)), jnp.zeros(n), jnp.zeros((n, obs_size)),
                  jnp.zeros(n), jnp.zeros(n), jnp.zeros((), jnp.int32), jnp.zeros((), jnp.int32))


def init_params(key: jax.Array, cfg: Config, obs_size: int, action_size: int) -> dict:
    actor, critic = _nets(cfg, action_size)
    k_a, k_c = jax.random.split(key)
    x, a = jnp.zeros((1, obs_size)), jnp.zeros((1, action_size))
    critic_params = critic.init(k_c, x, a)
    target = jax.tree_util.tree_map(jnp.copy, critic_params)  # its own buffers: a jitted update donates both
    return dict(actor=actor.init(k_a, x), critic=critic_params, target_critic=target,
                log_alpha=jnp.zeros(()))  # alpha starts at 1 (OGBench's LogParam)


def init(key: jax.Array, env, cfg: Config) -> TrainState:
    k_p, k_env, k_next = jax.random.split(key, 3)
    params = init_params(k_p, cfg, env.observation_size, env.action_size)
    env_state, episode_t = envloop.start(k_env, env, cfg.num_envs, cfg.episode_length, cfg.stagger_starts)
    return TrainState(params=params, opt_state=optax.adam(cfg.learning_rate).init(_trainable(params)),
                      replay=empty_replay(cfg, env.observation_size, env.action_size),
                      obs_norm=ObsNorm.init(env.observation_size) if cfg.normalize_obs else None, env_state=env_state,
                      episode_t=episode_t, key=k_next, env_steps=jnp.zeros((), jnp.int32))


def sample_action(actor_params, obs: jax.Array, key: jax.Array, cfg: Config,
                  action_size: int) -> tuple[jax.Array, jax.Array]:
    """(tanh(u), log pi of it), u ~ N(mean(obs), std(obs)) reparameterised; the log-prob includes tanh's Jacobian."""
    mean, log_std = _nets(cfg, action_size)[0].apply(actor_params, obs)
    eps = jax.random.normal(key, mean.shape)
    u = mean + jnp.exp(log_std) * eps
    gauss = jnp.sum(-0.5 * eps**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), -1)
    log_det = jnp.sum(2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u)), -1)  # log(1 - tanh(u)^2), stably
    return jnp.tanh(u), gauss - log_det


def deterministic_action(actor_params, obs: jax.Array, cfg: Config, action_size: int) -> jax.Array:
    """The expert's action: tanh of the policy's mean."""
    return jnp.tanh(_nets(cfg, action_size)[0].apply(actor_params, obs)[0])


def _aggregate(qs: jax.Array, cfg: Config) -> jax.Array:
    return qs.min(0) if cfg.q_aggregate == 'min' else qs.mean(0)


def critic_loss(critic_params, params: dict, batch: dict, key: jax.Array, cfg: Config,
                action_size: int) -> tuple[jax.Array, dict]:
    critic = _nets(cfg, action_size)[1]
    next_a, next_log_pi = sample_action(params['actor'], batch['next_obs'], key, cfg, action_size)
    next_q = _aggregate(critic.apply(params['target_critic'], batch['next_obs'], next_a), cfg)
    alpha = jnp.exp(params['log_alpha'])
    y = cfg.reward_scale * batch['reward'] + batch['discount'] * (next_q - alpha * next_log_pi)
    q = critic.apply(critic_params, batch['obs'], batch['action'])
    loss = jnp.mean((q - jax.lax.stop_gradient(y)) ** 2)
    return loss, dict(critic_loss=loss, q_mean=q.mean())


def actor_loss(actor_params, params: dict, batch: dict, key: jax.Array, cfg: Config,
               action_size: int) -> tuple[jax.Array, dict]:
    a, log_pi = sample_action(actor_params, batch['obs'], key, cfg, action_size)
    q = _aggregate(_nets(cfg, action_size)[1].apply(params['critic'], batch['obs'], a), cfg)
    loss = jnp.mean(jnp.exp(params['log_alpha']) * log_pi - q)
    return loss, dict(actor_loss=loss, entropy=-log_pi.mean(), log_pi=log_pi)


def temperature_loss(log_alpha: jax.Array, entropy: jax.Array, cfg: Config, action_size: int) -> jax.Array:
    return jnp.exp(log_alpha) * (jax.lax.stop_gradient(entropy) + cfg.target_entropy_scale * action_size)


def _trainable(params: dict) -> dict:
    return {k: params[k] for k in ('actor', 'critic', 'log_alpha')}  # the target critic follows by tau


def update(params: dict, opt_state, batch: dict, key: jax.Array, cfg: Config, action_size: int):
    """One SAC update on a batch (obs, action, reward, next_obs, discount; `sample`'s, normalised where the
    learner normalises): (params, opt_state, metrics)."""
    chex.assert_rank(batch['reward'], 1)
    k_c, k_a = jax.random.split(key)

    def total(p):
        c, cm = critic_loss(p['critic'], params, batch, k_c, cfg, action_size)
        a, am = actor_loss(p['actor'], params, batch, k_a, cfg, action_size)
        t = temperature_loss(p['log_alpha'], am['entropy'], cfg, action_size)
        return c + a + t, dict(cm, actor_loss=am['actor_loss'], entropy=am['entropy'], temperature_loss=t,
                               alpha=jnp.exp(p['log_alpha']))

    trainable = _trainable(params)
    grads, m = jax.grad(total, has_aux=True)(trainable)
    updates, opt_state = optax.adam(cfg.learning_rate).update(grads, opt_state, trainable)
    new = dict(optax.apply_updates(trainable, updates))
    new['target_critic'] = jax.tree_util.tree_map(lambda t, c: (1 - cfg.tau) * t + cfg.tau * c,
                                                  params['target_critic'], new['critic'])
    return new, opt_state, m


def insert(replay: Replay, obs, action, reward, next_obs, mask, ended) -> Replay:
    """The batch of transitions written at the ring's next slots (the oldest overwritten once it is full)."""
    n, size = obs.shape[0], replay.obs.shape[0]
    idx = (replay.insert_at + jnp.arange(n)) % size
    return Replay(replay.obs.at[idx].set(obs), replay.action.at[idx].set(action), replay.reward.at[idx].set(reward),
                  replay.next_obs.at[idx].set(next_obs), replay.mask.at[idx].set(mask),
                  replay.ended.at[idx].set(ended), (replay.insert_at + n) % size, jnp.minimum(replay.size + n, size))


def sample(replay: Replay, key: jax.Array, batch_size: int, discount: float, n_step: int = 1,
           num_envs: int = 1) -> dict:
    """`batch_size` filled slots drawn uniformly, each with its n-step return (the module docstring): obs,
    action, reward (R), next_obs (s' of the last transition summed) and discount (d). The replay holds
    rounds of `num_envs` transitions, so an env's next transition lies `num_envs` slots on."""
    size = replay.obs.shape[0]
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(replay.size, 1))
    newest_row = ((replay.insert_at - num_envs) % size) // num_envs
    ahead = (newest_row - idx // num_envs) % (size // num_envs)  # later transitions of the same env in the replay
    ret, scale = jnp.zeros(batch_size), jnp.ones(batch_size)
    next_obs, bootstrap = replay.next_obs[idx], replay.mask[idx]
    going = jnp.ones(batch_size, bool)
    for k in range(n_step):
        j = (idx + k * num_envs) % size
        take = going & (k <= ahead)
        ret = ret + jnp.where(take, scale * replay.reward[j], 0.0)
        scale = jnp.where(take, scale * discount, scale)
        next_obs = jnp.where(take[:, None], replay.next_obs[j], next_obs)
        bootstrap = jnp.where(take, replay.mask[j], bootstrap)
        going = take & (replay.ended[j] == 0)
    return dict(obs=replay.obs[idx], action=replay.action[idx], reward=ret, next_obs=next_obs,
                discount=scale * bootstrap)


def iteration(state: TrainState, env, cfg: Config) -> tuple[TrainState, dict]:
    """unroll_length rounds of a batched env step and its updates (the module docstring)."""
    chex.assert_shape(state.episode_t, (cfg.num_envs,))
    key, k_reset, k_roll = jax.random.split(state.key, 3)
    fresh = jax.vmap(env.reset)(jax.random.split(k_reset, cfg.num_envs))
    size_a = env.action_size
    no_update = dict(critic_loss=0.0, q_mean=0.0, actor_loss=0.0, entropy=0.0, temperature_loss=0.0, alpha=0.0)

    def round_(carry, k):
        params, opt_state, replay, norm, s, t, steps = carry
        k_act, k_rand, k_upd = jax.random.split(k, 3)
        norm = None if norm is None else norm.update(s.obs)
        policy_a, _ = sample_action(params['actor'], _normalized(norm, s.obs), k_act, cfg, size_a)
        random_a = jax.random.uniform(k_rand, policy_a.shape, minval=-1.0, maxval=1.0)
        a = jnp.where(steps < cfg.seed_steps, random_a, policy_a)
        out = envloop.step(env, s, t, a, fresh, cfg.episode_length)
        replay = insert(replay, s.obs, a, out.reached.reward, out.reached.obs, 1.0 - out.terminated,
                        (out.terminated | out.truncated).astype(jnp.float32))
        steps = steps + cfg.num_envs

        def updates(po):
            def one(c, ku):
                p, o = c
                k_b, k_u = jax.random.split(ku)
                b = sample(replay, k_b, cfg.batch_size, cfg.discount, cfg.n_step, cfg.num_envs)
                b = dict(b, obs=_normalized(norm, b['obs']), next_obs=_normalized(norm, b['next_obs']))
                p, o, m = update(p, o, b, k_u, cfg, size_a)
                return (p, o), m

            (p, o), m = jax.lax.scan(one, po, jax.random.split(k_upd, cfg.updates_per_step))
            return p, o, {k: v.mean() for k, v in m.items()}

        def skip(po):
            return po[0], po[1], {k: jnp.zeros(()) for k in no_update}

        ready = (replay.size >= cfg.seed_steps) & (cfg.updates_per_step > 0)
        params, opt_state, m = jax.lax.cond(ready, updates, skip, (params, opt_state))
        log = dict(m, updated=ready.astype(jnp.float32), reward=out.reached.reward, metrics=out.reached.metrics)
        return (params, opt_state, replay, norm, out.after, out.episode_t, steps), log

    carry = (state.params, state.opt_state, state.replay, state.obs_norm, state.env_state, state.episode_t,
             state.env_steps)
    (params, opt_state, replay, obs_norm, env_state, episode_t, steps), log = jax.lax.scan(
        round_, carry, jax.random.split(k_roll, cfg.unroll_length))
    done = jnp.maximum(log['updated'].sum(), 1.0)  # losses: means over the rounds that updated
    metrics = {k: jnp.sum(log[k] * log['updated']) / done for k in no_update}
    metrics.update(reward_per_step=log['reward'].mean(), replay_size=replay.size.astype(jnp.float32),
                   **envloop.env_metrics(log['metrics']))
    return state.replace(params=params, opt_state=opt_state, replay=replay, obs_norm=obs_norm, env_state=env_state,
                         episode_t=episode_t, key=key, env_steps=steps), metrics
