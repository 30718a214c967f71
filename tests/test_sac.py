"""SAC: its losses and replay ring, that it learns a toy direction task, and its sittings through the trainer."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from hgr_mjx.experts.learners import sac
from hgr_mjx.experts import trainer
from tests.test_experts import ToyDirection, _toy_measure

TINY = sac.Config(num_envs=16, unroll_length=8, updates_per_step=4, batch_size=64, episode_length=10,
                  learning_rate=3e-3, replay_size=4096, seed_steps=256, actor_hidden=(32,), critic_hidden=(32,))


def _episode_return(act, env, episodes: int = 256) -> float:
    """Mean return of `act` over the toy's 10-step episodes (a random policy scores about 0)."""
    s = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), episodes))
    total, alive = jnp.zeros(episodes), jnp.ones(episodes)
    for _ in range(10):
        s = jax.vmap(env.step)(s, act(s.obs))
        total, alive = total + alive * s.reward, alive * (1 - s.done)
    return float(total.mean())


@pytest.mark.parametrize('cfg, alignment', [(TINY, 0.8), (dataclasses.replace(TINY, n_step=3, normalize_obs=True), 0.5)],
                         ids=['ogbench', 'gpu-shaped'])
def test_sac_learns_to_follow_the_direction(cfg, alignment):
    """OGBench's SAC, and the humanoid's GPU shape (3-step returns, normalised observations), learn the toy
    task. Both reach the same return (about 6 of 10 steps' reward); the longer returns see sooner that
    pushing x past 3 ends the episode, so they follow z less closely."""
    env = ToyDirection()
    state = sac.init(jax.random.PRNGKey(0), env, cfg)
    step = jax.jit(lambda s: sac.iteration(s, env, cfg))
    state, first = step(state)  # 128 env steps, below seed_steps: random actions, no update yet
    assert float(first['critic_loss']) == 0.0 and int(state.replay.size) == 128
    assert abs(float(first['reward_per_step'])) < 0.2
    for _ in range(40):
        state, m = step(state)
    assert int(state.env_steps) == 41 * 128 and int(state.replay.size) == 4096  # the ring is full
    assert float(m['alpha']) < 1.0 and float(m['critic_loss']) > 0  # the temperature fell towards the target
    act = jax.jit(lambda o: sac.act(sac.policy_of(state), o, cfg, 2))
    obs = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 256)).obs
    a = act(obs)
    assert np.all(np.abs(np.asarray(a)) < 1.0)
    assert float(jnp.mean(jnp.sum(a * obs[:, :2], -1))) > alignment  # the expert follows z
    assert _episode_return(act, env) > 5.0


def test_replay_ring_overwrites_the_oldest():
    cfg = dataclasses.replace(TINY, num_envs=2, replay_size=5, seed_steps=0)
    replay = sac.empty_replay(cfg, 3, 2)
    for k in range(3):  # 3 batches of 2: the sixth transition overwrites the first
        v = jnp.arange(2.0) + 2 * k
        replay = sac.insert(replay, jnp.tile(v[:, None], (1, 3)), jnp.zeros((2, 2)), v, -v[:, None] * jnp.ones(3),
                            jnp.ones(2), jnp.zeros(2))
    assert int(replay.size) == 5 and int(replay.insert_at) == 1
    np.testing.assert_array_equal(replay.reward, [5.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(replay.next_obs[:, 0], -np.asarray(replay.reward))
    batch = sac.sample(sac.insert(sac.empty_replay(cfg, 3, 2), jnp.ones((2, 3)), jnp.zeros((2, 2)),
                              jnp.array([7.0, 8.0]), jnp.ones((2, 3)), jnp.ones(2), jnp.zeros(2)),
                       jax.random.PRNGKey(0), 64, discount=0.9)
    assert set(np.asarray(batch['reward']).tolist()) == {7.0, 8.0}  # only filled slots are drawn
    np.testing.assert_allclose(batch['discount'], 0.9)


def test_n_step_returns_stay_in_the_env_and_stop_at_episode_ends_and_the_newest():
    """Two envs, 4 rounds in a ring of 5 rounds: each slot's 3-step return sums its own env's next rewards,
    stops after a termination (no bootstrap) or a time-out (bootstrap) and at the newest round."""
    n_envs, gamma = 2, 0.5
    cfg = dataclasses.replace(TINY, num_envs=n_envs, replay_size=10, seed_steps=0, n_step=3)
    replay = sac.empty_replay(cfg, 1, 1)
    # env 0: rewards 1, 2, 4, 8 with a time-out after the second; env 1: 10, 20, 40, 80, terminated at the third
    rewards = [(1.0, 10.0), (2.0, 20.0), (4.0, 40.0), (8.0, 80.0)]
    mask = [(1, 1), (1, 1), (1, 0), (1, 1)]
    ended = [(0, 0), (1, 0), (0, 1), (0, 0)]
    for t in range(4):
        r = jnp.array(rewards[t])
        replay = sac.insert(replay, jnp.full((2, 1), float(t)), jnp.zeros((2, 1)), r, jnp.full((2, 1), t + 1.0),
                            jnp.array(mask[t], float), jnp.array(ended[t], float))
    b = sac.sample(replay, jax.random.PRNGKey(0), 256, gamma, n_step=3, num_envs=n_envs)
    got = {(float(o), float(r)) for o, r in zip(b['obs'][:, 0], b['reward'])}
    want = {  # (round, R): env 0 then env 1 of each round
        (0.0, 1 + 0.5 * 2), (0.0, 10 + 0.5 * 20 + 0.25 * 40),
        (1.0, 2.0), (1.0, 20 + 0.5 * 40),
        (2.0, 4 + 0.5 * 8), (2.0, 40.0),
        (3.0, 8.0), (3.0, 80.0)}
    assert got == want
    for o, r, nxt, d in zip(b['obs'][:, 0], b['reward'], b['next_obs'][:, 0], b['discount']):
        o, r, nxt, d = float(o), float(r), float(nxt), float(d)
        steps = {(0.0, 2.0): 2, (0.0, 30.0): 3, (1.0, 2.0): 1, (1.0, 40.0): 2, (2.0, 8.0): 2, (2.0, 40.0): 1,
                 (3.0, 8.0): 1, (3.0, 80.0): 1}[(o, r)]
        assert nxt == o + steps  # the last summed transition's next observation
        terminated = (o, r) in {(0.0, 30.0), (1.0, 40.0), (2.0, 40.0)}
        assert d == pytest.approx(0.0 if terminated else gamma ** steps)
    with pytest.raises(ValueError, match='multiple of num_envs'):
        dataclasses.replace(TINY, num_envs=3, replay_size=10, seed_steps=0, n_step=2)


def test_tanh_gaussian_log_prob_is_the_density_of_the_action():
    """log pi(a) = log N(u) - sum log(1 - tanh(u)^2): its density integrates to 1 over [-1, 1] (1-D, numerically)."""
    cfg = dataclasses.replace(TINY, actor_hidden=(8,))
    params = sac.init_params(jax.random.PRNGKey(3), cfg, 3, 1)
    obs = jnp.tile(jnp.array([[0.3, -0.2, 0.5]]), (200_000, 1))
    a, log_pi = sac.sample_action(params['actor'], obs, jax.random.PRNGKey(4), cfg, 1)
    mean, log_std = sac._nets(cfg, 1)[0].apply(params['actor'], obs[:1])
    u = np.arctanh(np.clip(np.asarray(a[:, 0]), -1 + 1e-7, 1 - 1e-7))
    std = float(np.exp(log_std[0, 0]))
    expected = (-0.5 * ((u - float(mean[0, 0])) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
                - np.log(1 - np.tanh(u) ** 2))
    np.testing.assert_allclose(np.asarray(log_pi), expected, rtol=2e-3, atol=2e-3)
    hist, edges = np.histogram(np.asarray(a[:, 0]), bins=50, range=(-1, 1), density=True)
    centres = (edges[1:] + edges[:-1]) / 2
    u_c = np.arctanh(centres)
    dens = np.exp(-0.5 * ((u_c - float(mean[0, 0])) / std) ** 2) / (std * np.sqrt(2 * np.pi)) / (1 - centres**2)
    np.testing.assert_allclose(hist[2:-2], dens[2:-2], atol=0.05)  # the edge bins average a steep density


def test_losses_follow_their_formulas():
    """The critic's target bootstraps through the mask; the temperature rises when the entropy is below target."""
    cfg = dataclasses.replace(TINY, actor_hidden=(8,), critic_hidden=(8,), discount=0.9)
    params = sac.init_params(jax.random.PRNGKey(0), cfg, 3, 2)
    batch = dict(obs=jnp.ones((4, 3)), action=jnp.zeros((4, 2)), reward=jnp.arange(4.0), next_obs=jnp.ones((4, 3)),
                 discount=0.9 * jnp.array([1.0, 0.0, 1.0, 0.0]))
    key = jax.random.PRNGKey(1)
    loss, _ = sac.critic_loss(params['critic'], params, batch, key, cfg, 2)
    critic = sac._nets(cfg, 2)[1]
    next_a, next_log_pi = sac.sample_action(params['actor'], batch['next_obs'], key, cfg, 2)
    next_q = critic.apply(params['target_critic'], batch['next_obs'], next_a).min(0)
    y = batch['reward'] + batch['discount'] * (next_q - next_log_pi)  # alpha = 1 at init
    q = critic.apply(params['critic'], batch['obs'], batch['action'])
    np.testing.assert_allclose(float(loss), float(jnp.mean((q - y) ** 2)), rtol=1e-5)
    # d/d log alpha of alpha (H - target) is alpha (H - target): negative (alpha grows) when H < target = -1
    g = jax.grad(lambda la: sac.temperature_loss(la, jnp.array(-3.0), cfg, 2))(jnp.zeros(()))
    assert float(g) == pytest.approx(-3.0 + 1.0)
    opt_state = optax.adam(cfg.learning_rate).init({k: params[k] for k in ('actor', 'critic', 'log_alpha')})
    new, _, _ = sac.update(params, opt_state, batch, key, cfg, 2)
    moved = jax.tree_util.tree_map(lambda a, b: float(jnp.max(jnp.abs(a - b))), new['target_critic'],
                                   params['target_critic'])
    gap = jax.tree_util.tree_map(lambda a, b: float(jnp.max(jnp.abs(a - b))), new['critic'], params['critic'])
    for mv, gp in zip(jax.tree_util.tree_leaves(moved), jax.tree_util.tree_leaves(gap)):
        assert mv == pytest.approx(cfg.tau * gp, rel=1e-2)  # the target moves tau of the way


def test_a_resumed_sitting_goes_on_from_the_saved_replay(tmp_path):
    """The train state a sitting saves holds the replay (observations and actions in bfloat16) and the
    normaliser; restored onto fresh envs, the next iteration updates at once instead of refilling."""
    cfg = dataclasses.replace(TINY, n_step=3, normalize_obs=True)
    env = ToyDirection()
    step = jax.jit(lambda s: sac.iteration(s, env, cfg))
    state = sac.init(jax.random.PRNGKey(0), env, cfg)
    for _ in range(3):
        state, _ = step(state)
    assert int(state.replay.size) == 384 > cfg.seed_steps
    trainer.save(str(tmp_path), sac.policy_of(state), dict(algorithm='sac', config=dataclasses.asdict(cfg)),
                 train_state=sac.resumable(state))
    fresh = sac.init(jax.random.PRNGKey(1), env, cfg)
    assert int(fresh.replay.size) == 0
    resumed = trainer.restore_train_state(str(tmp_path), fresh, 'toy')
    for name in ('obs', 'action', 'next_obs', 'reward', 'mask', 'ended'):
        np.testing.assert_allclose(getattr(resumed.replay, name), getattr(state.replay, name), rtol=1e-2, atol=1e-2)
        assert getattr(resumed.replay, name).dtype == jnp.float32
    assert int(resumed.replay.size) == 384 and int(resumed.replay.insert_at) == int(state.replay.insert_at)
    np.testing.assert_array_equal(resumed.obs_norm.mean, state.obs_norm.mean)
    assert int(resumed.env_steps) == int(state.env_steps)
    _, m = step(resumed)
    assert float(m['critic_loss']) > 0  # updated from the first round: the replay was not empty
    obs = jax.random.normal(jax.random.PRNGKey(2), (5, 3))  # the saved policy normalises as the learner did
    np.testing.assert_allclose(trainer.load_policy(str(tmp_path), 3, 2, 'toy')(obs),
                               sac.act(sac.policy_of(state), obs, cfg, 2), rtol=1e-5, atol=1e-6)


def test_trainer_runs_sac_sittings(tmp_path):
    """`--algorithm sac`: a sitting saves the actor and the learner's name, resumes (with its replay), and its
    policy loads; flags of the other learner, and an --algorithm that contradicts the saved one, are errors."""
    from hgr_mjx.experts.learners import ppo

    small_ppo = ppo.Config(num_envs=16, unroll_length=4, num_minibatches=2, update_epochs=1, episode_length=8,
                           policy_hidden=(8,), value_hidden=(8,))
    parser = trainer.build_parser('toy', 'toy expert', str(tmp_path / 'package'), {'ppo': small_ppo, 'sac': TINY},
                                  env_steps=128 * 3)
    out = str(tmp_path / 'sac')
    assert trainer.main(parser, ToyDirection(), _toy_measure, ['--algorithm', 'sac', '--out', out, '--keep-train-state',
                                                               '--batch-size', '32', '--log-every', '1']) == 0
    meta = json.load(open(f'{out}/expert.json'))
    assert meta['algorithm'] == 'sac' and meta['config']['batch_size'] == 32 and meta['env_steps'] == 3 * 128
    assert len(meta['curve']) == 3 and 'env/speed' in meta['curve'][-1]
    act = trainer.load_policy(out, 3, 2, 'toy')
    assert act(jnp.zeros((5, 3))).shape == (5, 2)
    out2 = str(tmp_path / 'sac2')
    assert trainer.main(parser, ToyDirection(), _toy_measure, ['--resume', out, '--out', out2, '--env-steps', '128',
                                                               '--override', 'tau=0.01', '--no-measure']) == 0
    meta2 = json.load(open(f'{out2}/expert.json'))
    assert meta2['algorithm'] == 'sac' and meta2['env_steps'] == 4 * 128 and meta2['config']['tau'] == 0.01
    with pytest.raises(ValueError, match='was trained with sac'):
        trainer.main(parser, ToyDirection(), _toy_measure, ['--resume', out, '--out', out2, '--algorithm', 'ppo'])
    with pytest.raises(ValueError, match='--clip-eps is not a setting of sac'):
        trainer.main(parser, ToyDirection(), _toy_measure, ['--algorithm', 'sac', '--clip-eps', '0.2', '--out', out2])
    with pytest.raises(ValueError, match='--override actor_hidden=4: unknown'):
        trainer.main(parser, ToyDirection(), _toy_measure, ['--resume', out, '--out', out2, '--override',
                                                            'actor_hidden=4'])
    ppo_out = str(tmp_path / 'ppo')  # the first learner stays the default, its flags its own
    assert trainer.main(parser, ToyDirection(), _toy_measure, ['--out', ppo_out, '--env-steps', '64',
                                                               '--policy-hidden', '4', '4', '--no-measure']) == 0
    meta3 = json.load(open(f'{ppo_out}/expert.json'))
    assert meta3['algorithm'] == 'ppo' and meta3['config']['policy_hidden'] == [4, 4]
