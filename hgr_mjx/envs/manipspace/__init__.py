"""OGBench's manipulation space (its `manipspace`): the UR5e arm with its IK and action pipeline, the
cube model, its step and renderer, and the cube envs."""
