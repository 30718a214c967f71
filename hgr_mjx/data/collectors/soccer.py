"""Batched AntSoccer collectors following OGBench's `generate_antsoccer.py`.

Two deterministic experts act, each action then gets N(0, sigma) noise and is clipped:
  * walk (`experts.ant`): input [ob[2:15], ob[22:36], d], d the unit direction to a target (in
    the medium maze to the target's BFS subgoal from the ant);
  * dribble (`experts.antball`): input [ob[2:15], ob[17:42], ball - agent, g - ball], g the goal
    (arena: a goal farther than 10 m from the ball is pulled in to 10 m on the same line; medium:
    the goal's BFS subgoal from the ball).
navigate: agent, ball and goal start in 3 distinct free cells (each with its U(+-1) noise). The
ant walks to the ball while it is farther than 2 m, else dribbles; after each success (the ball
within 0.5 m of the goal) a new goal is drawn over all free cells. OGBench's stuck rule: after
step 150, if the ant's xy stayed within 2 m of the new xy over the last 150 rows, it walks to a
random free cell's centre until within 0.5 m (the last 150 xy are a ring buffer in the carry).
stitch: per episode a fair coin picks walk-to-goal (the ball ignored) or dribble (the ball starts
in the ant's cell, with its own noise); no new goals, no stuck rule.
Rows are OGBench's (ob_t before the step, a_t, terminal at t = L - 1, qpos/qvel before the step).
"""

from __future__ import annotations

import functools
from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct

from hgr_mjx.data.collectors import maze
from hgr_mjx.data.collectors.rollout import batched
from hgr_mjx.data.recipes import DatasetRecipe
from hgr_mjx.envs.locomaze import maps
from hgr_mjx.envs.locomaze.soccer import BALL_QPOS, AntSoccer

STUCK_AFTER, STUCK_WINDOW, STUCK_RADIUS = 150, 150, 2.0  # OGBench's stuck rule
WALK_TO_BALL_BEYOND = 2.0  # navigate walks to the ball while it is farther than this
VIRTUAL_GOAL_RADIUS = 0.5
ARENA_DRIBBLE_REACH = 10.0  # the dribbling expert's goals are at most this far from the ball in the arena
WALK, DRIBBLE, UNSTICK = 0, 1, 2  # which expert acted, and why (the rows' 'mode')

WalkPolicy = Callable[[jax.Array, jax.Array], jax.Array]  # (ant obs qpos||qvel (29), unit direction) -> action
DribblePolicy = Callable[[jax.Array, jax.Array], jax.Array]  # (soccer obs (42), goal xy) -> action


@struct.dataclass
class SoccerState:
    """Per-episode carry of the collection scan."""

    data: object  # mjx.Data
    obs: jax.Array
    goal_xy: jax.Array
    dribble_episode: jax.Array  # stitch: this episode dribbles (else it walks to the goal)
    virtual_xy: jax.Array  # the unstick target
    virtual_on: jax.Array
    recent_xy: jax.Array  # (STUCK_WINDOW, 2) the ant xy of the last rows, slot t % STUCK_WINDOW
    key: jax.Array
    goals_reached: jax.Array


def _three_cells(tables: maps.MazeTables, key: jax.Array) -> jax.Array:
    """Three distinct free cells, uniformly (OGBench's np.random.choice(..., 3, replace=False))."""
    free = jnp.asarray(tables.free_cells)
    return free[jax.random.choice(key, free.shape[0], (3,), replace=False)]


def dribble_goal(env: AntSoccer, ball_xy: jax.Array, goal_xy: jax.Array) -> jax.Array:
    """Where the dribbling expert is told to take the ball: arena, the goal pulled in to 10 m of
    the ball; medium, the goal's BFS subgoal from the ball."""
    if env.maze_type == 'arena':
        gap = goal_xy - ball_xy
        dist = jnp.linalg.norm(gap)
        return jnp.where(dist > ARENA_DRIBBLE_REACH, ball_xy + ARENA_DRIBBLE_REACH * gap / jnp.maximum(dist, 1e-9),
                         goal_xy)
    return maps.oracle_subgoal_xy(env.tables, ball_xy, goal_xy)


def walk_direction(env: AntSoccer, agent_xy: jax.Array, target_xy: jax.Array) -> jax.Array:
    """Unit direction from the ant to a target (in a maze, to the target's BFS subgoal)."""
    if env.maze_type != 'arena':
        target_xy = maps.oracle_subgoal_xy(env.tables, agent_xy, target_xy)
    gap = target_xy - agent_xy
    return gap / (jnp.linalg.norm(gap) + 1e-6)


def ant_observation(obs42: jax.Array) -> jax.Array:
    """The ant's own observation (qpos || qvel, 29) inside an AntSoccer observation."""
    return jnp.concatenate([obs42[..., :BALL_QPOS], obs42[..., BALL_QPOS + 7:BALL_QPOS + 7 + 14]], axis=-1)


@functools.lru_cache(maxsize=None)
def make_collector(env: AntSoccer, recipe: DatasetRecipe, policy: tuple[WalkPolicy, DribblePolicy]
                   ) -> tuple[Callable, Callable]:
    """(init_fn, chunk_fn) for batched collection, as `rollout.batched` returns them; `policy` is the
    pair (walk, dribble)."""
    walk, dribble = policy
    if recipe.dataset_type not in ('navigate', 'stitch'):
        raise ValueError(f'{recipe.name}: AntSoccer has navigate and stitch datasets, not {recipe.dataset_type!r}')
    tables = env.tables
    free = jnp.asarray(tables.free_cells)
    length, stitch = recipe.episode_length, recipe.dataset_type == 'stitch'

    def init_one(key):
        k_cells, k_coin, k_reset, k_run = jax.random.split(key, 4)
        agent_ij, ball_ij, goal_ij = _three_cells(tables, k_cells)
        dribble_episode = stitch & jax.random.bernoulli(k_coin)
        ball_ij = jnp.where(dribble_episode, agent_ij, ball_ij)
        st = env.reset_to_cells(k_reset, agent_ij, goal_ij, ball_ij)
        return SoccerState(data=st.data, obs=st.obs, goal_xy=st.target, dribble_episode=dribble_episode,
                           virtual_xy=jnp.zeros(2), virtual_on=jnp.zeros((), bool),
                           recent_xy=jnp.zeros((STUCK_WINDOW, 2)), key=k_run, goals_reached=jnp.zeros((), jnp.int32))

    def step_one(c: SoccerState, t):
        key, k_noise, k_goal, k_goal_noise, k_virtual = jax.random.split(c.key, 5)
        agent_xy, ball_xy = c.obs[:2], c.obs[BALL_QPOS:BALL_QPOS + 2]
        if stitch:
            mode = jnp.where(c.dribble_episode, DRIBBLE, WALK)
            walk_target = c.goal_xy
        else:
            near_ball = jnp.linalg.norm(agent_xy - ball_xy) <= WALK_TO_BALL_BEYOND
            mode = jnp.where(c.virtual_on, UNSTICK, jnp.where(near_ball, DRIBBLE, WALK))
            walk_target = jnp.where(c.virtual_on, c.virtual_xy, ball_xy)
        walk_action = walk(ant_observation(c.obs), walk_direction(env, agent_xy, walk_target))
        dribble_action = dribble(c.obs, dribble_goal(env, ball_xy, c.goal_xy))
        clean = jnp.where(mode == DRIBBLE, dribble_action, walk_action)
        action = jnp.clip(clean + recipe.noise * jax.random.normal(k_noise, (env.action_size,)), -1.0, 1.0)
        data = env.physics_step(c.data, action)
        next_obs = env.observe(data)
        success = env.is_success(env.success_xy(data), c.goal_xy)
        virtual_on = c.virtual_on & (jnp.linalg.norm(c.virtual_xy - next_obs[:2]) > VIRTUAL_GOAL_RADIUS)
        goal_xy, virtual_xy, stuck = c.goal_xy, c.virtual_xy, jnp.zeros((), bool)
        if not stitch:
            new_goal = env.noisy_cell_xy(k_goal_noise, free[jax.random.randint(k_goal, (), 0, free.shape[0])])
            goal_xy = jnp.where(success, new_goal, goal_xy)
            spread = jnp.linalg.norm(c.recent_xy - next_obs[:2], axis=-1).max()  # rows t - 150 .. t - 1
            stuck = (t > STUCK_AFTER) & ~virtual_on & (spread <= STUCK_RADIUS)
            cell = free[jax.random.randint(k_virtual, (), 0, free.shape[0])]
            virtual_xy = jnp.where(stuck, maps.ij_to_xy(cell).astype(jnp.float32), virtual_xy)
            virtual_on = virtual_on | stuck
        row = dict(observations=c.obs, actions=action, terminals=t == length - 1, qpos=c.data.qpos, qvel=c.data.qvel,
                   success=success, mode=mode, stuck=stuck, goal=c.goal_xy)
        new = SoccerState(data=data, obs=next_obs, goal_xy=goal_xy, dribble_episode=c.dribble_episode,
                          virtual_xy=virtual_xy, virtual_on=virtual_on,
                          recent_xy=c.recent_xy.at[t % STUCK_WINDOW].set(agent_xy), key=key,
                          goals_reached=c.goals_reached + (success & (t < length)).astype(jnp.int32))
        return new, row

    return batched(init_one, step_one)


def soccer_stats(rows: dict, n_train: int, length: int) -> dict:
    """Statistics of the training episodes: the rows each expert acted in, and stuck events."""
    m = n_train * length
    mode = rows['mode'][:m]
    return dict(dribble_fraction=round(float((mode == DRIBBLE).mean()), 4),
                unstick_fraction=round(float((mode == UNSTICK).mean()), 4),
                stuck_events_per_episode=round(float(rows['stuck'][:m].sum() / n_train), 3))


def policy(recipe: DatasetRecipe, expert_dir: str | None = None, ball_expert_dir: str | None = None
           ) -> tuple[WalkPolicy, DribblePolicy]:
    """The pair (walk, dribble): the ant expert (`expert_dir` or its package) and the dribbling expert
    (`ball_expert_dir` or its package)."""
    return maze.load_expert('ant', expert_dir), maze.load_expert('antball', ball_expert_dir)


def stats(recipe: DatasetRecipe, rows: dict, n_train: int) -> dict:
    """`soccer_stats`, then the mazes' (`maze.stats`: goals per half on navigate, the ant upright)."""
    return {**soccer_stats(rows, n_train, recipe.episode_length), **maze.stats(recipe, rows, n_train)}
