"""OGBench's locomotion mazes (its `locomaze`): the maps, the MJCF builder, the maze base and the point,
ant, soccer and humanoid envs."""
