"""The humanoid locomotion expert: train (`python -m hgr_mjx.experts.humanoid`), save, load, measure.

OGBench records its HumanoidMaze datasets with a direction-following humanoid whose SAC checkpoint
(40M steps) cannot be downloaded here, so hgr_mjx trains its own with `experts.ppo` on
`envs.humanoid_direction.HumanoidDirection` (OGBench's online-humanoid-xy recipe: random fallen
starts, so the policy learns to get up, then to walk along a direction redrawn every 200 steps), with
training aids for PPO: a dense head-height bonus, a share of upright starts and, off by default, restarts
of upright starts that fall (`--height-bonus`, `--standing-starts`, `--fall-restart-height`;
HumanoidDirection's docstring). `--algorithm sac` trains it with `experts.sac` instead, on OGBench's
humanoid SAC recipe shaped for the GPU, and the task reward alone (`SAC_DEFAULTS`).
Humanoid walking is slow to learn: train in sittings (`--max-minutes`, `--keep-train-state`,
`--resume DIR`). Files, sittings and flags are `experts.trainer`'s; the policy goes into `--out`
(default: `hgr_mjx/experts/humanoid/` inside the package).

Contract (OGBench's humanoid expert): input = the HumanoidMaze observation without xy (67) || a
unit direction (2), output = 21 actions in [-1, 1], deterministic. `load_policy()` returns
act(obs_69, direction) for HumanoidMaze observations, batched over leading axes.
Quality (`measure`, deterministic 1000-step episodes): the mean speed along the commanded
direction once up, the upright fraction (torso z axis within 26 degrees of vertical, which sitting up
also is), and the time to get up (the first step from which the stand term stays above 0.9 for a
second), with the fraction of episodes that do (speed and time None where none does).
"""

from __future__ import annotations

import os

import chex
import jax
import jax.numpy as jnp

from hgr_mjx.envs.locomaze import humanoid_body
from hgr_mjx.experts.humanoid.env import HumanoidDirection, expert_observation
from hgr_mjx.experts.learners import ppo, sac
from hgr_mjx.experts import trainer
from hgr_mjx.runtime import use_cpu_xla_flags

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))  # its policy/ and expert.json live here
OBS_SIZE, ACTION_SIZE = 69, 21
PROG = 'python -m hgr_mjx.experts.humanoid'
# MuJoCo Playground's PPO settings for the DMC humanoid (the same stand term; but its episodes start
# standing at qpos0, where OGBench's start fallen): unroll 30, discount 0.995, learning rate 1e-3,
# entropy 1e-2, 16 epochs over minibatches of 30,720 samples (8 per iteration at 8192 envs). They were
# tuned for standing starts, so they carry over only to the upright share of the episodes
# (`STANDING_STARTS`, the training aid below), not to getting up, which is what fails here. Its reward scale 10 is for DMC's rewards of at most
# 1 per step; this reward is ~3.5 per step at 1 m/s, so it is not scaled.
# Staggered starts: the stand term is ~0 once the humanoid lies (after ~20 steps of random actions it
# is below 1e-6), so the falls right after a reset are where PPO first learns; with every env reset
# together, whole iterations would hold none.
# tanh-squashed actions, as in the Brax PPO those settings are tuned for: with clipped samples, entropy 1e-2
# and a stand term still ~0, the std grew from 1 to ~45 in 12M steps (the Gaussian entropy 29 -> 111).
DEFAULTS = ppo.Config(unroll_length=30, discount=0.995, learning_rate=1e-3, entropy_coef=1e-2, update_epochs=16,
                      num_minibatches=8, reward_scale=1.0, stagger_starts=True, tanh_squash=True)
# HumanoidDirection's training aids. On the task reward alone this PPO did not learn: 36M env steps from
# scratch left the head at 0.16 m (lying) and the stand term at 0.007; nor did 24M steps with a potential-based
# head-height shaping (weight 10), which pays only for the rise and charges (1 - discount) * phi for holding it
# (benchmarks/results/humanoid_expert_train_{tanh_resumed,potential}_NVIDIA_H200.json). With these aids the
# head rose from 0.4 to 0.7 m in 14M steps (humanoid_expert_train_aids_*.json). A bonus of at most 0.5 keeps
# standing (stand term 1) worth more than sitting or kneeling.
HEIGHT_BONUS, STANDING_STARTS = 0.5, 0.5
# `--algorithm sac`: OGBench's humanoid SAC (LayerNorm critics of (1024,) x 3, the mean of the two Qs) on the task
# reward alone, OGBench's resets and no aids, shaped for one GPU (docs/deviations.md): 2048 envs side by side
# and 4 updates of 8192 transitions per batched step (16 replayed samples per env step, OGBench's 256 per 4
# steps are 64), so 40M env steps take about 78k updates where OGBench's take 10M; 3-step returns and
# normalised observations, as such wide-batch runs need; learning rate 3e-4 for the larger batches. OGBench's
# own shape is `--num-envs 1 --updates-per-step 1 ...` away, at 10M sequential updates.
SAC_DEFAULTS = sac.Config(num_envs=2048, unroll_length=16, updates_per_step=4, batch_size=8192, learning_rate=3e-4,
                          replay_size=2048 * 512, seed_steps=2048 * 32, n_step=3, normalize_obs=True,
                          critic_hidden=(1024, 1024, 1024), critic_layer_norm=True, q_aggregate='mean')
AIDS = {ppo.NAME: dict(height_bonus=HEIGHT_BONUS, standing_starts=STANDING_STARTS),
        sac.NAME: dict(height_bonus=0.0, standing_starts=0.0)}
# Got up: the stand term above GOT_UP for GOT_UP_SECONDS on end. A reset drops the humanoid from a root
# height of 1.5 m, and in 45 % of 128 measured fallen starts the stand term passed 0.9 within the first 10
# steps of the fall (head still high, torso near vertical): a one-step threshold counted those as got up.
GOT_UP, GOT_UP_SECONDS = 0.9, 1.0
save = trainer.save


def get_up_steps(stand: jax.Array, hold: int, threshold: float = GOT_UP) -> jax.Array:
    """stand (T, n) -> (n,) int32: the first step t (0-based) with stand[t:t + hold] all above threshold, or
    -1 where no such window lies inside the T steps."""
    chex.assert_rank(stand, 2)
    above = jnp.cumsum(jnp.concatenate([jnp.zeros_like(stand[:1]), stand > threshold]), axis=0)
    held = (above[hold:] - above[:-hold]) == hold  # held[t]: steps t .. t + hold - 1 all above
    return jnp.where(held.any(axis=0), jnp.argmax(held, axis=0), -1).astype(jnp.int32)


def load_policy(path: str = PACKAGE_DIR):
    """act(obs_69, direction) -> action of a saved expert; FileNotFoundError if none is saved there."""
    act = trainer.load_policy(path, OBS_SIZE, ACTION_SIZE, PROG, 'humanoid')
    return lambda obs69, direction: act(expert_observation(obs69, direction))


def measure(env: HumanoidDirection, act_fn, key: jax.Array, num_envs: int = 128, steps: int = 1000) -> dict:
    """Deterministic episodes on the training env (see the module docstring)."""
    dt = humanoid_body.SUBSTEPS * float(env.mj_model.opt.timestep)
    hold = round(GOT_UP_SECONDS / dt)

    @jax.jit
    def rollout(k):
        state = jax.vmap(env.reset)(jax.random.split(k, num_envs))

        def body(s, _):
            s = jax.vmap(env.step)(s, act_fn(s.obs))
            return s, (s.metrics['speed_along_direction'], s.metrics['upright'], s.metrics['stand'])

        _, (speed, upright, stand) = jax.lax.scan(body, state, None, length=steps)
        up_at = get_up_steps(stand, hold)  # stand[t] follows step t + 1: getting up took up_at + 1 steps
        got_up = up_at >= 0
        up = got_up & (jnp.arange(steps)[:, None] >= up_at)  # (T, n): from the get-up on
        return (jnp.sum(speed * up) / jnp.maximum(up.sum(), 1), upright.mean(), got_up.mean(),
                jnp.sum(jnp.where(got_up, up_at + 1, 0)) / jnp.maximum(got_up.sum(), 1))

    speed, upright, got_up, up_steps = (float(x) for x in rollout(key))
    if got_up == 0:  # no episode got up: no speed once up, no time to get up
        speed, up_steps = None, None
    return dict(mean_speed_along_direction=speed, upright_fraction=upright, got_up_fraction=got_up,
                seconds_to_get_up=None if up_steps is None else up_steps * dt, episodes=num_envs, steps=steps)


def picture(env: HumanoidDirection, act_fn, key: jax.Array, path: str, num_envs: int = 4, steps: int = 1000,
            num_frames: int = 6) -> None:
    """`rollouts.png`: deterministic episodes from random fallen starts: their paths with the commanded
    directions, their head heights over time, and frames of the first one (where a renderer starts)."""
    import numpy as np

    from hgr_mjx import plots
    from hgr_mjx.envs.locomaze import humanoid_render

    @jax.jit
    def rollout(k):
        state = jax.vmap(env.reset)(jax.random.split(k, num_envs))

        def body(s, _):
            z = s.info['direction']  # the direction this step is rewarded along
            s = jax.vmap(env.step)(s, act_fn(s.obs))
            return s, (s.pipeline_state.qpos, s.pipeline_state.xpos[:, humanoid_body.HEAD, 2], z)

        _, (qpos, head_z, z) = jax.lax.scan(body, state, None, length=steps)
        return jnp.concatenate([state.pipeline_state.qpos[None], qpos]), head_z, z

    qpos, head_z, z = (np.asarray(x) for x in rollout(key))
    at = np.linspace(0, steps, num_frames).round().astype(int)
    frames, why = humanoid_render.render(qpos[at, 0])
    if frames is None:
        print(f'rollouts.png: no frames: {why}')
    dt = humanoid_body.SUBSTEPS * float(env.mj_model.opt.timestep)
    plots.plot_walks(path, qpos[..., :2], head_z, z, dt,
                     f'humanoid expert, {num_envs} deterministic episodes of {steps} steps from random fallen starts',
                     frames=frames, frame_steps=at)


def build_parser():
    p = trainer.build_parser(PROG, __doc__, PACKAGE_DIR, {ppo.NAME: DEFAULTS, sac.NAME: SAC_DEFAULTS},
                             env_steps=1_000_000_000)
    p.add_argument('--solver', nargs=2, type=int, default=[humanoid_body.LS_ITERATIONS, humanoid_body.SOLVER_ITERATIONS],
                   metavar=('LS', 'ITERS'),
                   help="cap the training env's solver at LS line-search steps and ITERS Newton iterations "
                        f"(default: HumanoidMaze's, {humanoid_body.LS_ITERATIONS} {humanoid_body.SOLVER_ITERATIONS}; "
                        "MuJoCo's limits are 50 100; `benchmarks.contact_caps --solver` measures the error)")
    p.add_argument('--height-bonus', type=float, default=None, metavar='C',
                   help='training aid: C * min(head z, 1.4) / 1.4 added to every step\'s reward (0 = the task reward '
                        f'alone, as in OGBench; default ppo: {HEIGHT_BONUS}, sac: 0)')
    p.add_argument('--standing-starts', type=float, default=None, metavar='F',
                   help='training aid: the fraction of episodes started upright instead of fallen (0 = all fallen, '
                        f'as in OGBench; default ppo: {STANDING_STARTS}, sac: 0); the quality is measured from fallen '
                        'starts')
    p.add_argument('--fall-restart-height', type=float, default=0.0, metavar='H',
                   help='training aid: an episode started upright ends as a time-out once the head is below H m, '
                        'and a new one starts (0 = off; default %(default)s). With --resume, the solver and the aids '
                        "saved in its expert.json replace these four flags (--override changes them)")
    return p


def main(argv: list[str] | None = None) -> int:
    use_cpu_xla_flags(serial_scheduler=True)  # before JAX starts its backends (runtime.SERIAL_SCHEDULER)
    parser = build_parser()
    args = parser.parse_args(argv)
    aids = {k: v if getattr(args, k) is None else getattr(args, k)
            for k, v in AIDS[trainer.algorithm_name(args, parser)].items()}
    settings = trainer.env_settings(args, PROG, dict(ls_iterations=args.solver[0], solver_iterations=args.solver[1],
                                                     **aids, fall_restart_height=args.fall_restart_height))
    env = HumanoidDirection(**settings)
    plain = HumanoidDirection(ls_iterations=settings['ls_iterations'], solver_iterations=settings['solver_iterations'])
    return trainer.main(parser, env, measure, argv, picture=picture, measure_env=plain, env_settings=settings)

