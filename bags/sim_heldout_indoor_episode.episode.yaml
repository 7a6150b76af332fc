# Episode settings of bags/sim_heldout_indoor_episode.mcap (see bags/README.md): a drive in the
# evaluation world indoor_07, which no bundled model was trained on.
min_goal_distance_m: 5.0
max_goal_distance_m: 8.0
