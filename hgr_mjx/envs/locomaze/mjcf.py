"""Builds the MuJoCo models of OGBench's maze tasks (point, ant, and the ant with the soccer ball).

The point agent is written here as MJCF with the same physics as OGBench's `point.xml`
(`tests/test_pointmaze_parity.py` proves the compiled models equal field by field). Walls are
added exactly as OGBench's `update_tree` adds them: one box per wall cell on the world body,
centre (4j - 4, 4i - 4, 1), half-size (2, 2, 1), contype = conaffinity = 1; the floor is moved
to the maze centre and resized. Purely visual geoms (goal marker, teleport pads) are left out:
they have contype = conaffinity = 0 and cannot change the physics.
"""

from __future__ import annotations

import mujoco

from hgr_mjx.envs.locomaze.maps import MAZE_HEIGHT, MAZE_UNIT, OFFSET, maze_map

# The point agent: a sphere of radius 0.7 on two slide joints, two (never driven) motors.
_POINT_AGENT = """
<mujoco model="hgr_mjx_pointmaze">
  <compiler inertiafromgeom="true" angle="degree" coordinate="local"/>
  <option timestep="0.02" integrator="RK4"{solver}/>
  {custom}
  <default>
    <joint limited="false" armature="0" damping="0"/>
    <geom condim="3" conaffinity="0" margin="0" friction="1 0.5 0.5" density="100" rgba=".7 .5 .3 1"/>
  </default>
  <worldbody>
    <light directional="true" pos="0 0 1.3" dir="0 0 -1.3" diffuse="1 1 1"/>
    <geom name="floor" type="plane" pos="{floor_pos}" size="{floor_size}" conaffinity="1" condim="3" rgba=".1 .14 .2 1"/>
    <body name="torso" pos="0 0 0">
      <geom name="pointbody" type="sphere" size="0.7" pos="0 0 0.7"/>
      <joint name="ballx" type="slide" axis="1 0 0" pos="0 0 0"/>
      <joint name="bally" type="slide" axis="0 1 0" pos="0 0 0"/>
    </body>
    {walls}
  </worldbody>
  <actuator>
    <motor joint="ballx" ctrlrange="-1 1" ctrllimited="true"/>
    <motor joint="bally" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""


WALL_GEOM_PREFIX = 'block'  # the wall geoms' names, block_<i>_<j>, as in OGBench's models


def wall_geoms_xml(maze_type: str) -> str:
    """OGBench's wall boxes for a maze, as MJCF geoms on the world body."""
    walls = maze_map(maze_type)
    half = MAZE_UNIT / 2
    z = MAZE_HEIGHT / 2 * MAZE_UNIT
    geoms = []
    for i in range(walls.shape[0]):
        for j in range(walls.shape[1]):
            if walls[i, j] == 1:
                x, y = j * MAZE_UNIT - OFFSET, i * MAZE_UNIT - OFFSET
                geoms.append(
                    f'<geom name="{WALL_GEOM_PREFIX}_{i}_{j}" type="box" pos="{x} {y} {z}" '
                    f'size="{half} {half} {z}" contype="1" conaffinity="1" rgba="1 1 1 1"/>'
                )
    return '\n    '.join(geoms)


def pointmaze_xml(maze_type: str, max_geom_pairs: int | None = None, ls_iterations: int | None = None,
                  solver_iterations: int | None = None) -> str:
    """MJCF text of a point maze.

    Args:
      maze_type: one of the OGBench maze types.
      max_geom_pairs: if set, MJX keeps only this many sphere-box candidate pairs per step (the
        nearest by bounding sphere). With boxes on a 4 m grid, at most 4 box centres lie within
        3.82 m of any point, and a box the sphere touches has its centre within 2.7 m on each
        axis (3.82 m away), so 4 pairs never drop a touching wall: the physics is unchanged.
      ls_iterations: if set, the solver's line-search cap (MuJoCo's default is 50). MJX runs
        its line search as a fixed-length scan, so under `vmap` every lane pays for all 50
        iterations; the point's line search converges in far fewer, and a cap it never
        reaches leaves the result unchanged (tests/test_pointmaze_parity.py checks both).
      solver_iterations: if set, the solver's iteration cap (MuJoCo's default is 100). MJX's
        solver is a `while_loop` that stops at convergence; under `vmap` it runs until the
        slowest lane converges. The point converges within 4 Newton iterations, so a cap of 4
        gives the same trajectories as the default (3 iterations do not: 2.5e-4 off).
    """
    walls = maze_map(maze_type)
    rows, cols = walls.shape
    custom, solver = _limits(max_geom_pairs, ls_iterations, solver_iterations)
    return _POINT_AGENT.format(
        custom=custom,
        solver=solver,
        floor_pos=f'{2 * (cols - 3)} {2 * (rows - 3)} 0',
        floor_size=f'{2 * cols} {2 * rows} 0.2',
        walls=wall_geoms_xml(maze_type),
    )


def pointmaze_model(maze_type: str, max_geom_pairs: int | None = None, ls_iterations: int | None = None,
                    solver_iterations: int | None = None) -> mujoco.MjModel:
    """Compiled C MuJoCo model of a point maze (see `pointmaze_xml`)."""
    return mujoco.MjModel.from_xml_string(pointmaze_xml(maze_type, max_geom_pairs, ls_iterations, solver_iterations))


# OGBench's ant (the Gym/D4RL ant with restricted hips and ankles): a sphere torso on a free joint
# and four two-segment capsule legs; motors in the order hip_4, ankle_4, hip_1, ankle_1, ...
_ANT_LEG = """
      <body name="{leg}" pos="0 0 0">
        <geom name="aux_{k}_geom" type="capsule" size="0.08" fromto="0 0 0 {x} {y} 0"/>
        <body name="aux_{k}" pos="{x} {y} 0">
          <joint name="hip_{k}" type="hinge" pos="0 0 0" axis="0 0 1" range="-30 30"/>
          <geom name="{thigh}" type="capsule" size="0.08" fromto="0 0 0 {x} {y} 0"/>
          <body pos="{x} {y} 0">
            <joint name="ankle_{k}" type="hinge" pos="0 0 0" axis="{axis}" range="{ankle}"/>
            <geom name="{shin}" type="capsule" size="0.08" fromto="0 0 0 {x2} {y2} 0"/>
          </body>
        </body>
      </body>"""
_ANT_LEGS = (  # (k, body, thigh geom, shin geom, direction, ankle axis, ankle range)
    (1, 'front_left_leg', 'left_leg_geom', 'left_ankle_geom', (1, 1), '-1 1 0', '30 70'),
    (2, 'front_right_leg', 'right_leg_geom', 'right_ankle_geom', (-1, 1), '1 1 0', '-70 -30'),
    (3, 'back_leg', 'back_leg_geom', 'third_ankle_geom', (-1, -1), '-1 1 0', '-70 -30'),
    (4, 'right_back_leg', 'rightback_leg_geom', 'fourth_ankle_geom', (1, -1), '1 1 0', '30 70'),
)
_ANT_AGENT = """
<mujoco model="hgr_mjx_antmaze">
  <compiler inertiafromgeom="true" angle="degree" coordinate="local"/>
  <option timestep="0.02" integrator="RK4"{solver}/>
  {custom}
  <default>
    <joint limited="true" armature="1" damping="1"/>
    <geom condim="3" conaffinity="0" margin="0.01" friction="1 0.5 0.5" solref=".02 1" solimp=".8 .8 .01"
          density="5.0" rgba=".7 .5 .3 1"/>
  </default>
  <worldbody>
    <light directional="true" pos="0 0 1.3" dir="0 0 -1.3" diffuse="1 1 1"/>
    <geom name="floor" type="plane" pos="{floor_pos}" size="{floor_size}" conaffinity="1" rgba=".1 .14 .2 1"/>
    <body name="torso" pos="0 0 0.75">
      <geom name="torso_geom" type="sphere" size="0.25" pos="0 0 0"/>
      <joint name="root" type="free" limited="false" pos="0 0 0" axis="0 0 1" margin="0.01" armature="0" damping="0"/>
      {legs}
    </body>
    {walls}{ball}
  </worldbody>
  <actuator>
    {motors}
  </actuator>
</mujoco>
"""
ANT_ACTUATED_JOINTS = ('hip_4', 'ankle_4', 'hip_1', 'ankle_1', 'hip_2', 'ankle_2', 'hip_3', 'ankle_3')


def _limits(max_geom_pairs, ls_iterations, solver_iterations, max_contact_points=None) -> tuple[str, str]:
    """(custom numerics, option attributes) for the MJX speed limits. mujoco-mjx 3.17 reads a
    limit at `numeric_data[id]`, not at the numeric's address, which is right only while every
    numeric before it holds one value: so the limits are the model's only numerics."""
    numerics = ''
    if max_geom_pairs is not None:
        numerics += f'<numeric name="max_geom_pairs" data="{int(max_geom_pairs)}"/>'
    if max_contact_points is not None:
        numerics += f'<numeric name="max_contact_points" data="{int(max_contact_points)}"/>'
    custom = f'<custom>{numerics}</custom>' if numerics else ''
    solver = '' if ls_iterations is None else f' ls_iterations="{int(ls_iterations)}"'
    solver += '' if solver_iterations is None else f' iterations="{int(solver_iterations)}"'
    return custom, solver


# AntSoccer's ball (OGBench's BallEnv and online AntBallEnv): a free sphere of radius 0.25 that takes the
# ant's geom defaults (density 5, margin 0.01, friction, solref, solimp) with condim 6 and priority 1.
# Its light (mode trackcom) is left out with the other visuals.
_BALL = """
    <body name="ball" pos="0 0 {z}">
      <freejoint name="ball_root"/>
      <geom name="ball" type="sphere" size="0.25" priority="1" conaffinity="1" condim="6" rgba=".9 .9 .9 1"/>
    </body>"""
BALL_MAZE_Z, BALL_FLOOR_Z = 0.5, 3.0  # the ball's starting height: in the mazes, and dropped in online-antball


def _ant_xml(walls: str, floor_pos: str, floor_size: str, max_geom_pairs, ls_iterations, solver_iterations,
             max_contact_points=None, ball_z: float | None = None) -> str:
    legs = ''.join(_ANT_LEG.format(k=k, leg=leg, thigh=thigh, shin=shin, x=0.2 * dx, y=0.2 * dy, x2=0.4 * dx,
                                   y2=0.4 * dy, axis=axis, ankle=ankle)
                   for k, leg, thigh, shin, (dx, dy), axis, ankle in _ANT_LEGS)
    motors = '\n    '.join(f'<motor ctrllimited="true" ctrlrange="-1.0 1.0" joint="{j}" gear="30"/>'
                            for j in ANT_ACTUATED_JOINTS)
    custom, solver = _limits(max_geom_pairs, ls_iterations, solver_iterations, max_contact_points)
    return _ANT_AGENT.format(custom=custom, solver=solver, floor_pos=floor_pos, floor_size=floor_size, legs=legs,
                             walls=walls, motors=motors, ball='' if ball_z is None else _BALL.format(z=ball_z))


def antmaze_xml(maze_type: str, max_geom_pairs: int | None = None, ls_iterations: int | None = None,
                solver_iterations: int | None = None, max_contact_points: int | None = None) -> str:
    """MJCF text of an ant maze: OGBench's ant.xml with the maze's walls and floor (see
    `pointmaze_xml` for the limits; max_contact_points, if set, keeps only that many of the
    contacts the kept pairs produce, the most penetrating). OGBench's `init_qpos` numeric is left
    out: MuJoCo ignores it, and it would shift the limits in mujoco-mjx 3.17 (see `_limits`)."""
    rows, cols = maze_map(maze_type).shape
    return _ant_xml(wall_geoms_xml(maze_type), f'{2 * (cols - 3)} {2 * (rows - 3)} 0', f'{2 * cols} {2 * rows} 0.2',
                    max_geom_pairs, ls_iterations, solver_iterations, max_contact_points)


def ant_floor_model(max_geom_pairs: int | None = None, ls_iterations: int | None = None,
                    solver_iterations: int | None = None, max_contact_points: int | None = None,
                    ball: bool = False) -> mujoco.MjModel:
    """OGBench's ant on the open floor of its online envs (a 40 x 40 plane; planes collide as
    infinite ones) (the `online-ant` training env's model); with ball, the ball dropped from 3 m
    (`online-antball`)."""
    return mujoco.MjModel.from_xml_string(_ant_xml('', '0 0 0', '40 40 40', max_geom_pairs, ls_iterations,
                                                   solver_iterations, max_contact_points,
                                                   BALL_FLOOR_Z if ball else None))


def antsoccer_model(maze_type: str, max_geom_pairs: int | None = None, ls_iterations: int | None = None,
                    solver_iterations: int | None = None, max_contact_points: int | None = None) -> mujoco.MjModel:
    """Compiled C MuJoCo model of an AntSoccer map: the ant maze plus OGBench's ball at z 0.5."""
    rows, cols = maze_map(maze_type).shape
    return mujoco.MjModel.from_xml_string(_ant_xml(
        wall_geoms_xml(maze_type), f'{2 * (cols - 3)} {2 * (rows - 3)} 0', f'{2 * cols} {2 * rows} 0.2',
        max_geom_pairs, ls_iterations, solver_iterations, max_contact_points, BALL_MAZE_Z))


def antmaze_model(maze_type: str, max_geom_pairs: int | None = None, ls_iterations: int | None = None,
                  solver_iterations: int | None = None, max_contact_points: int | None = None) -> mujoco.MjModel:
    """Compiled C MuJoCo model of an ant maze (see `antmaze_xml`)."""
    return mujoco.MjModel.from_xml_string(antmaze_xml(maze_type, max_geom_pairs, ls_iterations, solver_iterations,
                                                      max_contact_points))
