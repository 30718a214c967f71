"""OGBench's scripted cube play oracle (`manipspace/oracles/plan/{plan_oracle,cube_plan}.py`) in JAX.

A plan moves one cube from its pose to a target pose through 11 keyframes (pose = xyz + yaw,
plus a grasp value), placed `SEGMENT_DT` = 0.4 s apart by DURATIONS and each (but the first)
jittered by U(+-0.2) * 0.4 s:

  initial (the effector now) -> pick (0.1 + U(0, 0.1) above the cube) -> pick_start, pick_end
  (at the cube; the grasp closes at pick_end) -> postpick (= pick) -> clearance -> place
  (0.1 + U(0, 0.1) above the target) -> place_start, place_end (at the target; opens at
  place_end) -> postplace (= place) -> final (a random arm pose).

Yaws are symmetry-aware: the pick yaw is the one of the cube's 9 yaws + i * pi/2 (i = -4..4)
nearest the effector's yaw mapped to [0, 2 pi), the place yaw likewise from the pick yaw. The
clearance point is the SE(3) geodesic midpoint of postpick and place (its xy on the screw
motion's arc, its yaw halfway), at the effector's initial height, plus U([-.1, -.1, 0], [.1, .1, .2]).
The plan samples the keyframes every control step (0.05 s) while t < the last keyframe's time:
xyz and grasp linearly, yaw by SLERP. It adds N(0, 1) * [.05, .05, .05, .3, 1] * 0.1 noise,
smoothed over time by a Gaussian of sigma 0.5 steps (scipy's gaussian_filter1d: radius 2,
'reflect' ends at the plan's own length).

Step k of a plan (k = 0, 1, ... since it was made) acts toward plan point min(k, L - 1):
action = clip((point - (pinch xyz, pinch yaw, opening)) / [.05, .05, .05, .3, 1], -1, 1); the yaw
difference is not wrapped, as in OGBench, so near +-pi the arm turns the long way. The plan is
done at k = L - 1, and the caller then makes the next one from the state after that step.

Random numbers come in as `PlanDraws`, so a test can feed OGBench's own draws.
"""

from __future__ import annotations

import math

import chex
import jax
import jax.numpy as jnp
from flax import struct

from hgr_mjx.envs.manipspace.arm_control import ACTION_SCALE

SEGMENT_DT = 0.4  # s between keyframes at duration 1
CONTROL_DT = 0.05  # s per env step (25 substeps of 2 ms): the plan's sampling period
DURATIONS = (1.0, 1.5, 1.0, 1.0, 1.0, 1.0, 1.5, 1.0, 1.0, 1.0)  # x SEGMENT_DT, keyframe k -> k + 1
JITTER = 0.2  # keyframe times after the first move by U(+-JITTER) * SEGMENT_DT
GRASPS = (0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0)  # per keyframe: closes at pick_end, opens at place_end
HOVER = (0.1, 0.1)  # pick / place heights above the cube: HOVER[0] + U(0, HOVER[1])
CLEARANCE_LOW, CLEARANCE_HIGH = (-0.1, -0.1, 0.0), (0.1, 0.1, 0.2)
NOISE = 0.1  # OGBench's --noise
NOISE_SIGMA = 0.5  # OGBench's --noise_smoothing (steps)
NOISE_RADIUS = int(4.0 * NOISE_SIGMA + 0.5)  # scipy's truncate=4
SYMMETRIES = 4  # a cube looks the same every pi / 2 of yaw
# Longest plan: the last keyframe at most (sum(DURATIONS) + JITTER) * SEGMENT_DT.
MAX_PLAN = math.ceil((sum(DURATIONS) + JITTER) * SEGMENT_DT / CONTROL_DT)


@struct.dataclass
class PlanDraws:
    """The random numbers of one plan, in OGBench's units."""

    final_pos: jax.Array  # (3,) the final pinch position, U(the arm sampling box)
    final_yaw: jax.Array  # () U(-pi, pi)
    hover: jax.Array  # (2,) U(0, 0.1): pick and place heights above HOVER[0]
    clearance: jax.Array  # (3,) U(CLEARANCE_LOW, CLEARANCE_HIGH)
    jitter: jax.Array  # (10,) U(-1, 1), keyframes 1..10
    noise: jax.Array  # (MAX_PLAN, 5) N(0, 1)


@struct.dataclass
class Plan:
    """A plan in progress."""

    points: jax.Array  # (MAX_PLAN, 5): pinch xyz, yaw, grasp per control step (rows >= length repeat the last)
    length: jax.Array  # () int32, L: the plan's control steps
    step: jax.Array  # () int32, k: steps taken since the plan was made


def draw(key: jax.Array, arm_box: tuple) -> PlanDraws:
    """One plan's random numbers; `arm_box` = (low xyz, high xyz) of the final pinch position."""
    ks = jax.random.split(key, 6)
    lo, hi = jnp.asarray(arm_box[0]), jnp.asarray(arm_box[1])
    return PlanDraws(
        final_pos=jax.random.uniform(ks[0], (3,), minval=lo, maxval=hi),
        final_yaw=jax.random.uniform(ks[1], (), minval=-jnp.pi, maxval=jnp.pi),
        hover=jax.random.uniform(ks[2], (2,), maxval=HOVER[1]),
        clearance=jax.random.uniform(ks[3], (3,), minval=jnp.asarray(CLEARANCE_LOW), maxval=jnp.asarray(CLEARANCE_HIGH)),
        jitter=jax.random.uniform(ks[4], (len(DURATIONS),), minval=-1.0, maxval=1.0),
        noise=jax.random.normal(ks[5], (MAX_PLAN, 5)))


def wrap(angle: jax.Array) -> jax.Array:
    """An angle in (-pi, pi] (what OGBench's SO3.log and compute_yaw_radians give for z rotations)."""
    return jnp.arctan2(jnp.sin(angle), jnp.cos(angle))


def positive_yaw(yaw: jax.Array) -> jax.Array:
    """OGBench's `get_yaw`: the yaw in [0, 2 pi)."""
    y = wrap(yaw)
    return jnp.where(y < 0.0, y + 2 * jnp.pi, y)


def shortest_yaw(effector_yaw: jax.Array, object_yaw: jax.Array) -> jax.Array:
    """OGBench's `shortest_yaw`: of object_yaw + i * 2 pi / 4 (i = -4..4), the nearest effector_yaw
    (both as given, no wrapping: OGBench passes them through `get_yaw`)."""
    sym = object_yaw + jnp.arange(-SYMMETRIES, SYMMETRIES + 1) * (2 * jnp.pi / SYMMETRIES)
    return sym[jnp.argmin(jnp.abs(effector_yaw - sym))]


def se2_midpoint(p0: jax.Array, yaw0: jax.Array, p1: jax.Array, yaw1: jax.Array) -> tuple[jax.Array, jax.Array]:
    """xy and yaw of OGBench's `lie.interpolate(T0, T1)` (alpha 0.5) for two z-rotation poses: T0 exp(log(T0^-1 T1) / 2).

    With theta = wrap(yaw1 - yaw0) and xy as complex numbers, the midpoint is
    p0 + (p1 - p0) / (1 + exp(i theta / 2)): SE(3)'s V(theta / 2) / (2 V(theta)) for a rotation about z.
    """
    theta = wrap(yaw1 - yaw0)
    c, s = 1.0 + jnp.cos(theta / 2), jnp.sin(theta / 2)  # 1 + e^{i theta/2} = c + i s
    d = p1[:2] - p0[:2]
    den = c * c + s * s
    xy = p0[:2] + jnp.stack([d[0] * c + d[1] * s, d[1] * c - d[0] * s]) / den  # d / (c + i s)
    return xy, yaw0 + theta / 2


def keyframes(effector_pos: jax.Array, effector_yaw: jax.Array, cube_pos: jax.Array, cube_yaw: jax.Array,
              target_pos: jax.Array, target_yaw: jax.Array, draws: PlanDraws):
    """(times (11,), xyz (11, 3), yaw (11,), grasp (11,)) of OGBench's `compute_keyframes`."""
    pick_yaw = shortest_yaw(positive_yaw(effector_yaw), positive_yaw(cube_yaw))
    place_yaw = shortest_yaw(positive_yaw(pick_yaw), positive_yaw(target_yaw))
    up = lambda h: jnp.asarray([0.0, 0.0, 1.0]) * h  # noqa: E731
    pick = cube_pos + up(HOVER[0] + draws.hover[0])
    place = target_pos + up(HOVER[0] + draws.hover[1])
    mid_xy, mid_yaw = se2_midpoint(pick, pick_yaw, place, place_yaw)
    clearance = jnp.concatenate([mid_xy, effector_pos[2:]]) + draws.clearance
    xyz = jnp.stack([effector_pos, pick, cube_pos, cube_pos, pick, clearance, place, target_pos, target_pos, place,
                     draws.final_pos])
    yaw = jnp.stack([effector_yaw, pick_yaw, pick_yaw, pick_yaw, pick_yaw, mid_yaw, place_yaw, place_yaw, place_yaw,
                     place_yaw, draws.final_yaw])
    base = jnp.cumsum(jnp.asarray((0.0,) + DURATIONS)) * SEGMENT_DT
    times = base + jnp.concatenate([jnp.zeros(1), draws.jitter * JITTER * SEGMENT_DT])
    return times, xyz, yaw, jnp.asarray(GRASPS)


def smooth(noise: jax.Array, length: jax.Array) -> jax.Array:
    """scipy's gaussian_filter1d(noise[:length], sigma=0.5, axis=0) ('reflect' at both ends), in a
    fixed-size buffer; rows >= length are not meaningful."""
    offsets = jnp.arange(-NOISE_RADIUS, NOISE_RADIUS + 1)
    w = jnp.exp(-0.5 * (offsets / NOISE_SIGMA) ** 2)
    w = w / w.sum()
    idx = jnp.arange(noise.shape[0])[:, None] + offsets[None, :]
    idx = jnp.where(idx < 0, -idx - 1, jnp.where(idx >= length, 2 * length - idx - 1, idx))
    return jnp.einsum('j,ijd->id', w, noise[idx])


def make_plan(effector_pos: jax.Array, effector_yaw: jax.Array, cube_pos: jax.Array, cube_yaw: jax.Array,
              target_pos: jax.Array, target_yaw: jax.Array, draws: PlanDraws, noise: float = NOISE) -> Plan:
    """OGBench's `CubePlanOracle.reset` + `compute_plan`: the plan to move the cube at (cube_pos,
    cube_yaw) to (target_pos, target_yaw), from the pinch at (effector_pos, effector_yaw), with
    plan noise level `noise`."""
    chex.assert_shape([effector_pos, cube_pos, target_pos], [(3,)] * 3)
    times, xyz, yaw, grasp = keyframes(effector_pos, effector_yaw, cube_pos, cube_yaw, target_pos, target_yaw, draws)
    t = jnp.arange(MAX_PLAN) * CONTROL_DT
    length = jnp.sum(t < times[-1]).astype(jnp.int32)
    s = jnp.clip(jnp.searchsorted(times, t, side='right') - 1, 0, len(DURATIONS) - 1)
    alpha = (t - times[s]) / (times[s + 1] - times[s])
    lerp = lambda v: v[s] + alpha.reshape((-1,) + (1,) * (v.ndim - 1)) * (v[s + 1] - v[s])  # noqa: E731
    slerp_yaw = wrap(yaw[s] + jnp.clip(alpha, 0.0, 1.0) * wrap(yaw[s + 1] - yaw[s]))
    points = jnp.concatenate([lerp(xyz), slerp_yaw[:, None], lerp(grasp)[:, None]], -1)
    points = points + smooth(draws.noise * jnp.asarray(ACTION_SCALE) * noise, length)
    points = points[jnp.minimum(jnp.arange(MAX_PLAN), length - 1)]
    return Plan(points=points, length=length, step=jnp.zeros((), jnp.int32))


def act(plan: Plan, effector_pos: jax.Array, effector_yaw: jax.Array, opening: jax.Array
        ) -> tuple[jax.Array, jax.Array]:
    """(action (5,), done ()) of OGBench's `select_action` at the plan's current step."""
    idx = jnp.minimum(plan.step, plan.length - 1)
    done = plan.step >= plan.length - 1
    current = jnp.concatenate([effector_pos, effector_yaw[None], opening[None]])
    return jnp.clip((plan.points[idx] - current) / jnp.asarray(ACTION_SCALE), -1.0, 1.0), done


def next_plan(plan: Plan, fresh: Plan, done: jax.Array) -> Plan:
    """The plan after a step: `fresh` where the plan was done, else the same plan one step on."""
    return jax.tree.map(lambda a, b: jnp.where(done, a, b), fresh, plan.replace(step=plan.step + 1))
