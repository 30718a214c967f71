"""The model-equality check the maze parity tests share: our compiled MuJoCo model against OGBench's."""

from __future__ import annotations

import mujoco
import numpy as np

# Fields compared by value (model-wide) and per geom, by name.
FIELDS = ('body_mass', 'body_inertia', 'body_pos', 'body_ipos', 'jnt_type', 'jnt_axis', 'jnt_range', 'jnt_limited',
          'jnt_margin', 'dof_armature', 'dof_damping', 'actuator_gear', 'actuator_ctrlrange', 'actuator_trnid', 'qpos0',
          'opt.gravity', 'opt.timestep', 'opt.integrator', 'opt.cone', 'opt.solver')
GEOM_FIELDS = ('type', 'size', 'pos', 'quat', 'contype', 'conaffinity', 'condim', 'friction', 'margin', 'gap',
               'solref', 'solimp', 'priority')


def assert_models_equal(ours: mujoco.MjModel, ref: mujoco.MjModel, fields=FIELDS, geom_fields=GEOM_FIELDS) -> None:
    """Sizes, `fields` and every geom's `geom_fields` equal, except OGBench's visual `target` geom,
    which must not collide and which our models leave out."""
    for f in ('nq', 'nv', 'nu', 'nbody', 'njnt'):
        assert getattr(ours, f) == getattr(ref, f), f
    for f in fields:
        a, b = (np.asarray(eval(f'm.{f}', {'m': m})) for m in (ours, ref))
        np.testing.assert_array_equal(a, b, err_msg=f)
    names = [ref.geom(g).name for g in range(ref.ngeom)]
    assert ours.ngeom == ref.ngeom - names.count('target')
    for g, name in enumerate(names):
        ref_g = ref.geom(g)
        if name == 'target':
            assert ref_g.contype == 0 and ref_g.conaffinity == 0
            continue
        for f in geom_fields:
            np.testing.assert_allclose(getattr(ours.geom(name), f), getattr(ref_g, f), err_msg=f'{name}.{f}')
