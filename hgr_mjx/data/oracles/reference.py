"""OGBench's own cube play generator and oracle on C MuJoCo (the `ogbench` package), as the reference
that the MJX collector's statistics and the task oracle's success are compared with.

`ogbench_play` runs OGBench's data-collection env and `CubePlanOracle` in the loop of its
`generate_manipspace.py` (play): act, step, and on a finished plan a new target and plan.
`ogbench_task_oracle` runs the same oracle on the evaluation tasks with `task_oracle`'s choice of
cube (`data/collectors/play.py`), so both sides of a comparison use one rule. `ogbench_play_controls` records
the actuator controls and states of a play episode, for replaying the physics alone: on C MuJoCo
(`c_mujoco_replay`, `c_contact_census`) and on MJX (`mjx_replay`, `mjx_replay_measures`, `mjx_replay_speed`).
"""

from __future__ import annotations

import collections

import jax
import jax.numpy as jnp
import numpy as np

from hgr_mjx.data.collectors.play import choose_task_cube
from hgr_mjx.data.recipes import P_STACK
from hgr_mjx.envs.manipspace import cube
from hgr_mjx.records import compile_seconds, timed


def _env(env_type: str, **kwargs):
    import gymnasium
    import ogbench.manipspace  # noqa: F401  (registers cube-*-v0)

    return gymnasium.make(f'cube-{env_type}-v0', **kwargs)


def ogbench_model(env_type: str):
    """OGBench's compiled C MuJoCo model (`mujoco.MjModel`) of cube-<env_type>-v0, as its env steps it."""
    return _env(env_type).unwrapped._model


def c_mujoco_replay(mj, ref: dict, substeps: int, on_substep=None) -> tuple[np.ndarray, np.ndarray]:
    """`ref`'s recorded actuator controls (`ogbench_play_controls`) replayed on C MuJoCo model `mj` from
    its start state, `substeps` `mj_step`s per env step, calling `on_substep(data)` after each: the
    (qpos, qvel) after every env step, (T, nq) and (T, nv)."""
    import mujoco

    d = mujoco.MjData(mj)
    d.qpos[:], d.qvel[:] = ref['qpos0'], ref['qvel0']
    mujoco.mj_forward(mj, d)
    qpos, qvel = [], []
    for ctrl in ref['ctrl']:
        d.ctrl[:] = ctrl
        for _ in range(substeps):
            mujoco.mj_step(mj, d)
            if on_substep is not None:
                on_substep(d)
        qpos.append(d.qpos.copy())
        qvel.append(d.qvel.copy())
    return np.asarray(qpos), np.asarray(qvel)


def geom_pair_name(mj, a, b) -> str:
    """Geoms `a` and `b` of model `mj` as one pair's name: 'a-b' by geom name, sorted (an unnamed geom by
    its id), the same from either order and in any model that names its geoms alike."""
    return '-'.join(sorted(mj.geom(int(g)).name or str(int(g)) for g in (a, b)))


def c_contact_census(mj, ref: dict, substeps: int,
                     involving=None) -> tuple[np.ndarray, dict[str, int], np.ndarray, np.ndarray]:
    """`c_mujoco_replay` of `ref` on `mj`, counting contacts: (per substep, the number of contacts, only
    those with a geom in `involving` where given; per geom pair that touched, 'a-b' by name sorted (an
    unnamed geom by its id), the substeps it touched in; the replay's qpos and qvel)."""
    keep = None if involving is None else set(int(g) for g in involving)
    counts, pairs = [], collections.Counter()

    def census(d):
        found = [(a, b) for a, b in zip(d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon])
                 if keep is None or int(a) in keep or int(b) in keep]
        counts.append(len(found))
        pairs.update({geom_pair_name(mj, a, b) for a, b in found})

    qpos, qvel = c_mujoco_replay(mj, ref, substeps, census)
    return np.asarray(counts), dict(sorted(pairs.items())), qpos, qvel


def mjx_replay(env: cube.CubeEnv, ref: dict) -> dict:
    """`env.replay` of `ref`'s controls, jitted: the cubes' positions (T, n, 3) and velocities after every
    env step, and its compile and run seconds."""
    compiled, c_s = compile_seconds(jax.jit(env.replay), ref['qpos0'], ref['qvel0'], ref['ctrl'])
    (qpos, qvel), wall = timed(compiled, ref['qpos0'], ref['qvel0'], ref['ctrl'])
    pos, vel = env.cube_rows(np.asarray(qpos), np.asarray(qvel))
    return dict(qpos=np.asarray(qpos), cube_pos=pos, cube_vel=vel, compile_s=c_s, wall_s=wall)


def mjx_replay_measures(env: cube.CubeEnv, ref: dict, first_pos: np.ndarray | None = None, batch: int = 0,
                        batch_steps: int = 20) -> tuple[dict, dict]:
    """`mjx_replay` of `ref`, measured: (a result row's fields, the replay). The fields: the cubes' largest
    and mean distance from `ref`'s (m), their largest distance from `first_pos` (another replay's cube
    positions, None: this one's), the largest cube speed here and in `ref`, the compile and run seconds,
    and with `batch` > 0 the vmapped replay's compile seconds and speed (`mjx_replay_speed`)."""
    r = mjx_replay(env, ref)
    ref_pos, ref_vel = env.cube_rows(ref['qpos'], ref['qvel'])
    pos = r['cube_pos']
    err = np.linalg.norm(pos - ref_pos, axis=-1)
    first = pos if first_pos is None else first_pos
    row = dict(max_cube_err_m=round(float(err.max()), 5), mean_cube_err_m=round(float(err.mean()), 5),
               max_cube_diff_from_first_m=float(np.linalg.norm(pos - first, axis=-1).max()),
               max_cube_qvel=round(float(np.abs(r['cube_vel']).max()), 3),
               ogbench_max_cube_qvel=round(float(np.abs(ref_vel).max()), 3),
               compile_s=round(r['compile_s'], 1), wall_s=round(r['wall_s'], 1))
    if batch:
        b_c, speed = mjx_replay_speed(env, ref, batch, batch_steps)
        row.update(batch=batch, batch_compile_s=round(b_c, 1), env_steps_per_s=round(speed, 2))
    return row, r


def mjx_replay_speed(env: cube.CubeEnv, ref: dict, batch: int, steps: int) -> tuple[float, float]:
    """(compile seconds, env steps/s) of the vmapped replay of `ref`'s first `steps` env steps at `batch`
    (every lane the same episode: the solver does a grasp's work, not a resting arm's); the second of two
    timed calls."""
    tile = lambda x: jnp.broadcast_to(jnp.asarray(x), (batch,) + np.shape(x))  # noqa: E731
    args = tile(ref['qpos0']), tile(ref['qvel0']), tile(ref['ctrl'][:steps])
    compiled, c_s = compile_seconds(jax.jit(jax.vmap(env.replay)), *args)
    timed(compiled, *args)
    _, wall = timed(compiled, *args)
    return c_s, batch * steps / wall


def _oracle(env):
    from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle

    return CubePlanOracle(env=env, noise=0.1, noise_smoothing=0.5)


def ogbench_play(env_type: str, num_episodes: int, episode_length: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Episode-major rows of OGBench's play generator: observations, actions, qpos, plus per row
    plan_end and plan_success as `play.make_collector` records them."""
    env = _env(env_type, terminate_at_goal=False, mode='data_collection', max_episode_steps=episode_length)
    oracle = _oracle(env)
    np.random.seed(seed)  # the oracle and p_stack draw from numpy's global generator, as in OGBench
    rows = {k: [] for k in ('observations', 'actions', 'qpos', 'plan_end', 'plan_success')}
    for e in range(num_episodes):
        ob, info = env.reset(seed=seed * 100_003 + e)
        p_stack = np.random.uniform(*P_STACK[env_type])
        oracle.reset(ob, info)
        for _ in range(episode_length):
            action = np.clip(np.asarray(oracle.select_action(ob, info)), -1, 1)
            next_ob, _, _, _, info = env.step(action)
            rows['observations'].append(ob)
            rows['actions'].append(action)
            rows['qpos'].append(info['prev_qpos'])
            rows['plan_end'].append(oracle.done)
            rows['plan_success'].append(oracle.done and bool(info['success']))
            if oracle.done:
                agent_ob, agent_info = env.unwrapped.set_new_target(p_stack=p_stack)
                oracle.reset(agent_ob, agent_info)
            ob = next_ob
    return {k: np.asarray(v) for k, v in rows.items()}


def ogbench_play_controls(env_type: str, num_steps: int, seed: int = 0) -> dict[str, np.ndarray]:
    """OGBench's play generator on its own env (C MuJoCo) for `num_steps` env steps of one episode:
    the state it starts from (qpos0, qvel0), and per env step the actuator controls its action set
    (ctrl, (T, nu)) and the state after the step (qpos, qvel), with plan_end per step. Replaying the
    controls in another simulator compares the physics alone, the action pipeline left out."""
    env = _env(env_type, terminate_at_goal=False, mode='data_collection', max_episode_steps=num_steps + 1)
    u = env.unwrapped
    oracle = _oracle(env)
    np.random.seed(seed)
    ob, info = env.reset(seed=seed)
    p_stack = np.random.uniform(*P_STACK[env_type])
    oracle.reset(ob, info)
    rows = {k: [] for k in ('ctrl', 'qpos', 'qvel', 'plan_end')}
    out = dict(qpos0=u._data.qpos.copy(), qvel0=u._data.qvel.copy())
    for _ in range(num_steps):
        ob, _, _, _, info = env.step(np.clip(np.asarray(oracle.select_action(ob, info)), -1, 1))
        for k, v in (('ctrl', u._data.ctrl), ('qpos', u._data.qpos), ('qvel', u._data.qvel), ('plan_end', oracle.done)):
            rows[k].append(np.copy(v))
        if oracle.done:
            agent_ob, agent_info = u.set_new_target(p_stack=p_stack)
            oracle.reset(agent_ob, agent_info)
    return dict(out, **{k: np.asarray(v) for k, v in rows.items()})


def ogbench_play_touches(env_type: str, num_episodes: int, episode_length: int, seed: int = 0,
                         p_stack: float | None = None, geom_types: tuple[str, ...] = ('mesh', 'cylinder'),
                         max_states: int | None = None) -> list[tuple[np.ndarray, set[tuple[str, int]]]]:
    """The states of OGBench's play generator (its own env) in which a colliding geom of `geom_types`
    (default: those the cube model leaves out, the gripper's collision meshes and the wrist's
    cylinder) on a body other than a cube's touches a cube: (qpos, {(body, cube index)}) per such
    env step, at most `max_states`. `p_stack` defaults to the top of the recipe's range."""
    import mujoco

    env = _env(env_type, terminate_at_goal=False, mode='data_collection', max_episode_steps=episode_length + 1)
    u = env.unwrapped
    m = u._model
    # as ints: an np.int32 geom type is never found in a set (or tuple) of mjtGeom values
    types = {int(getattr(mujoco.mjtGeom, f'mjGEOM_{t.upper()}')) for t in geom_types}
    cubes = {m.geom(f'object_{i}').id: i for i in range(u._num_cubes)}
    touching = {g for g in range(m.ngeom) if int(m.geom_type[g]) in types and g not in cubes
                and (m.geom_contype[g] or m.geom_conaffinity[g])}
    p_stack = P_STACK[env_type][1] if p_stack is None else p_stack
    out = []
    np.random.seed(seed)
    for e in range(num_episodes):
        oracle = _oracle(env)
        ob, info = env.reset(seed=seed * 100_003 + e)
        oracle.reset(ob, info)
        for _ in range(episode_length):
            ob, _, _, _, info = env.step(np.clip(np.asarray(oracle.select_action(ob, info)), -1, 1))
            d = u._data
            pairs = [(int(a), int(b)) for a, b in zip(d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon])]
            touches = {(m.body(m.geom_bodyid[g]).name, cubes[c]) for a, b in pairs for g, c in ((a, b), (b, a))
                       if g in touching and c in cubes}
            if touches:
                out.append((d.qpos.copy(), touches))
                if max_states is not None and len(out) >= max_states:
                    return out
            if oracle.done:
                agent_ob, agent_info = u.set_new_target(p_stack=p_stack)
                oracle.reset(agent_ob, agent_info)
    return out


def ogbench_task_oracle(env_type: str, task_id: int, num_episodes: int, seed: int = 0) -> np.ndarray:
    """(num_episodes,) success of OGBench's plan oracle on evaluation task `task_id` of OGBench's env,
    the cube and its target chosen as `play.task_target` does."""
    env = _env(env_type)
    u = env.unwrapped
    oracle = _oracle(env)
    np.random.seed(seed)
    out = []
    for e in range(num_episodes):
        ob, info = env.reset(seed=seed * 100_003 + e, options=dict(task_id=task_id))
        goals = np.asarray([u._data.mocap_pos[m] for m in u._cube_target_mocap_ids])
        rng = np.random.default_rng(seed * 100_003 + e)

        def replan(info):
            cubes = np.asarray([info[f'privileged/block_{i}_pos'] for i in range(u._num_cubes)])
            i, target = choose_task_cube(cubes, goals, rng.uniform(*np.asarray(cube.TARGET_SAMPLING), size=2))
            info = dict(info, **{'privileged/target_block': int(i), 'privileged/target_block_pos': np.asarray(target),
                                 'privileged/target_block_yaw': np.zeros(1)})
            oracle.reset(ob, info)

        replan(info)
        success, done = False, False
        while not done:
            ob, _, terminated, truncated, info = env.step(np.clip(np.asarray(oracle.select_action(ob, info)), -1, 1))
            success, done = bool(info['success']), terminated or truncated
            if oracle.done and not done:
                replan(info)
        out.append(success)
    return np.asarray(out)
