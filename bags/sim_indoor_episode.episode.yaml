# Episode settings of bags/sim_indoor_episode.mcap (see bags/README.md).
min_goal_distance_m: 8.0
max_goal_distance_m: 12.0
