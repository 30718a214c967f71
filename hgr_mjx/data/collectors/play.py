"""The batched cube play collector: OGBench's `generate_manipspace.py --dataset_type=play`.

Each episode starts from the env's data-collection reset (`CubeEnv.collection_reset`) with its own
stacking probability p_stack ~ U(recipe.p_stack) and a plan (`oracles.cube_plan`) for the reset's
target. Per step, exactly as OGBench: the plan's action, the env step (no termination), and, once
the plan is done, a new target (`CubeEnv.new_target`, p_stack) and a new plan from the state after
that step. A row stores ob_t (before the step), a_t, terminal = (t == L - 1), and the physics
state before the step as qpos/qvel. Besides the rows, per step: `plan_end` (a plan finished at this
step) and `plan_success` (its cube was within 0.04 m of its target after the step).
"""

from __future__ import annotations

import functools
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hgr_mjx.data.collectors.rollout import batched
from hgr_mjx.data.oracles import cube_plan
from hgr_mjx.data.recipes import DatasetRecipe
from hgr_mjx.envs.manipspace import cube


@struct.dataclass
class PlayState:
    """Per-episode carry of the play scan."""

    data: object  # mjx.Data
    obs: jax.Array
    target: jax.Array  # () the cube the current plan moves
    plan: cube_plan.Plan
    p_stack: jax.Array
    key: jax.Array
    goals_reached: jax.Array  # plans that ended with their cube on target


def plan_move(env: cube.CubeEnv, key: jax.Array, data, index: jax.Array, target_pos: jax.Array,
              target_yaw: jax.Array, noise: float = cube_plan.NOISE) -> cube_plan.Plan:
    """The oracle's plan for moving cube `index` to (target_pos, target_yaw) from `data` (OGBench's
    `reset(ob, info)`)."""
    pos, yaw, _ = env.effector(data)
    return cube_plan.make_plan(pos, yaw, env.cube_pos(data)[index], cube.yaw_of_quat(env.cube_quat(data)[index]),
                               target_pos, target_yaw, cube_plan.draw(key, cube.ARM_SAMPLING), noise)


def new_plan(env: cube.CubeEnv, key: jax.Array, data, target: jax.Array, noise: float) -> cube_plan.Plan:
    """The plan for moving cube `target` to its mocap target (set by `CubeEnv.new_target`)."""
    mocap = jnp.asarray(env.mocap)[target]
    return plan_move(env, key, data, target, data.mocap_pos[mocap], cube.yaw_of_quat(data.mocap_quat[mocap]), noise)


@functools.lru_cache(maxsize=None)
def make_collector(env: cube.CubeEnv, recipe: DatasetRecipe, policy: None = None) -> tuple[Callable, Callable]:
    """(init_fn, chunk_fn) with `rollout.batched`'s contract, for a play recipe (the scripted oracle
    acts: `policy` must be None)."""
    if policy is not None:
        raise ValueError(f'{recipe.name}: the play collector takes no policy (its oracle acts)')
    length = recipe.episode_length

    def init_one(key):
        k_reset, k_stack, k_plan, k_run = jax.random.split(key, 4)
        data, target = env.collection_reset(k_reset)
        p_stack = jax.random.uniform(k_stack, minval=recipe.p_stack[0], maxval=recipe.p_stack[1])
        return PlayState(data=data, obs=env.observe(data), target=target,
                         plan=new_plan(env, k_plan, data, target, recipe.noise), p_stack=p_stack, key=k_run,
                         goals_reached=jnp.zeros((), jnp.int32))

    def step_one(c: PlayState, t):
        key, k_target, k_plan = jax.random.split(c.key, 3)
        action, done = cube_plan.act(c.plan, *env.effector(c.data))
        data = env.physics_step(c.data, action)
        success = env.cube_successes(data)[c.target]
        next_data, next_target = env.new_target(k_target, data, c.p_stack)
        plan = cube_plan.next_plan(c.plan, new_plan(env, k_plan, next_data, next_target, recipe.noise), done)
        data = data.replace(mocap_pos=jnp.where(done, next_data.mocap_pos, data.mocap_pos),
                            mocap_quat=jnp.where(done, next_data.mocap_quat, data.mocap_quat))
        row = dict(observations=c.obs, actions=action, terminals=t == length - 1, qpos=c.data.qpos,
                   qvel=c.data.qvel, plan_end=done, plan_success=done & success)
        new = PlayState(data=data, obs=env.observe(data), target=jnp.where(done, next_target, c.target), plan=plan,
                        p_stack=c.p_stack, key=key, goals_reached=c.goals_reached + (done & success).astype(jnp.int32))
        return new, row

    return batched(init_one, step_one)


COVERAGE_CELL = 0.05  # m: the table grid of `play_stats`' coverage
GRIPPER_OBS = 17  # observation entry of 3 * opening


def play_stats(observations: np.ndarray, plan_end: np.ndarray, plan_success: np.ndarray, num_cubes: int,
               length: int) -> dict:
    """How play episodes went, from episode-major rows of `length`: pick-place cycles (finished plans)
    per episode, the oracle's success (finished plans whose cube ended within 0.04 m of its target),
    the fraction of rows with the gripper more than half closed, and cube coverage: per episode, the
    fraction of the table's 5 cm cells (the cube sampling box) that some cube's centre visits."""
    n = observations.shape[0] // length
    obs = observations[: n * length].reshape(n, length, -1)
    ends = plan_end[: n * length].reshape(n, length)
    lo, hi = np.asarray(cube.OBJECT_SAMPLING[0]), np.asarray(cube.OBJECT_SAMPLING[1])
    shape = np.ceil((hi - lo) / COVERAGE_CELL - 1e-9).astype(int)
    coverage = []
    for e in range(n):
        seen = np.zeros(shape, bool)
        for i in range(num_cubes):
            xy = obs[e, :, 19 + 9 * i: 21 + 9 * i] / cube.XYZ_SCALE + np.asarray(cube.XYZ_CENTER[:2])
            inside = np.all((xy >= lo) & (xy < hi), axis=-1)
            cell = np.floor((xy[inside] - lo) / COVERAGE_CELL).astype(int)
            seen[cell[:, 0], cell[:, 1]] = True
        coverage.append(seen.mean())
    return dict(pick_place_cycles_per_episode=round(float(ends.sum(1).mean()), 3),
                oracle_success=round(float(plan_success[: n * length].sum() / max(ends.sum(), 1)), 4),
                gripper_closed_fraction=round(float(np.mean(obs[..., GRIPPER_OBS] / cube.GRIPPER_SCALE > 0.5)), 4),
                cube_coverage=round(float(np.mean(coverage)), 4))


def choose_task_cube(cubes: jax.Array, goals: jax.Array, park_xy: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The task oracle's next move on an evaluation task: (cube index, its target xyz).

    hgr_mjx's rule (OGBench ships the plan oracle but no evaluation-task driver): of the cubes not
    yet within 0.04 m of their goals, that are on top (nothing on them) and whose goal spot is free
    (no other cube within 0.04 m in xy at or above the goal's level less 0.02 m), the one with the
    lowest goal (then the lowest index) goes to its goal. If none is free (a swap), the first such
    cube not on its goal is parked at `park_xy` on the table. Works on numpy or jax arrays.
    """
    n = cubes.shape[0]
    other = ~jnp.eye(n, dtype=bool)
    at_goal = jnp.linalg.norm(cubes - goals, axis=-1) <= cube.SUCCESS_RADIUS
    near_goal = jnp.linalg.norm(cubes[None, :, :2] - goals[:, None, :2], axis=-1) < cube.SUCCESS_RADIUS  # [i, j]
    blocked = jnp.any(near_goal & (cubes[None, :, 2] >= goals[:, None, 2] - cube.STACK_Z / 2) & other, axis=1)
    near = jnp.linalg.norm(cubes[:, None, :2] - cubes[None, :, :2], axis=-1) < cube.TOP_RADIUS
    top = ~jnp.any(near & (cubes[None, :, 2] > cubes[:, None, 2]) & other, axis=1)
    movable = ~at_goal & top
    free = movable & ~blocked
    order = jnp.where(free, goals[:, 2], jnp.inf)
    best = jnp.argmin(order)
    park = jnp.argmax(movable)
    parked = jnp.concatenate([jnp.asarray(park_xy), jnp.asarray([cube.cube_model.CUBE_Z])])
    use_goal = jnp.any(free)
    index = jnp.where(use_goal, best, park)
    return index, jnp.where(use_goal, goals[best], parked)


@struct.dataclass
class TaskOracleState:
    """Per-episode carry of `task_oracle_rollout`."""

    env: object  # core.EnvState
    plan: cube_plan.Plan
    key: jax.Array


def _task_plan(env: cube.CubeEnv, key: jax.Array, data, goals: jax.Array) -> cube_plan.Plan:
    k_park, k_plan = jax.random.split(key)
    park = jax.random.uniform(k_park, (2,), minval=jnp.asarray(cube.TARGET_SAMPLING[0]),
                              maxval=jnp.asarray(cube.TARGET_SAMPLING[1]))
    index, target = choose_task_cube(env.cube_pos(data), goals, park)
    return plan_move(env, k_plan, data, index, target, jnp.zeros(()))


def task_oracle_rollout(env: cube.CubeEnv, key: jax.Array, task_ids: jax.Array, steps: int | None = None):
    """The plan oracle on a batch of evaluation episodes (task ids in 1..5): the env's evaluation reset
    and step, `choose_task_cube` at every new plan, targets with yaw 0 (the goals' orientation).
    Returns the (initial, final) EnvState batches (the final `success` is the episode's). Jittable;
    `steps` (static) defaults to the time limit."""
    steps = env.max_episode_steps if steps is None else steps

    def init(k, task):
        k_reset, k_plan, k_run = jax.random.split(k, 3)
        state = env.reset(k_reset, task)
        goals = state.target.reshape(env.num_cubes, 3)
        return TaskOracleState(env=state, plan=_task_plan(env, k_plan, state.data, goals), key=k_run)

    def step(c: TaskOracleState, _):
        key, k_plan = jax.random.split(c.key)
        action, done = cube_plan.act(c.plan, *env.effector(c.env.data))
        state = env.step(c.env, action)
        fresh = _task_plan(env, k_plan, state.data, state.target.reshape(env.num_cubes, 3))
        return TaskOracleState(env=state, plan=cube_plan.next_plan(c.plan, fresh, done), key=key), None

    state = jax.vmap(init)(jax.random.split(key, task_ids.shape[0]), task_ids)
    final, _ = jax.lax.scan(lambda s, x: (jax.vmap(step)(s, None)[0], None), state, None, length=steps)
    return state.env, final.env


def policy(recipe: DatasetRecipe, expert_dir: str | None = None, ball_expert_dir: str | None = None) -> None:
    """Play needs no expert: its scripted oracle acts."""
    return None


def stats(recipe: DatasetRecipe, rows: dict[str, np.ndarray], n_train: int) -> dict:
    """`play_stats` of the training episodes."""
    m, length = n_train * recipe.episode_length, recipe.episode_length
    num_cubes = (rows['observations'].shape[1] - 19) // 9
    return play_stats(rows['observations'][:m], rows['plan_end'][:m], rows['plan_success'][:m], num_cubes, length)
