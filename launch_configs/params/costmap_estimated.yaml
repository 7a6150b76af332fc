# costmap_node's settings for estimated (monocular) depth, spelled out: its defaults. Also read by
# `navid costmap replay --params` so an offline map of a depth_node log matches the node's.
costmap_node:
  ros__parameters:
    depth_source: estimated
    fusion: fused
    tsdf:
      voxel_m: 0.05
      truncation_m: 0.15
      max_range_m: 8.0
      carve_stride: 3
      # Near views outvote far ones: a measurement at range r counts min(1, (2 m / r)^2).
      weight_falloff_m: 2.0
    costmap:
      ground_clearance_m: 0.1
      robot_height_m: 0.8
      safety_distance_m: 0.6
      unobserved_cost: 0.3
      smoothing_sigma_m: 0.1
      min_weight: 1.0
      # A band voxel is an obstacle when its fused signed distance is below this (behind the surface).
      obstacle_below_sdf_m: -0.075
      # Obstacle cells more than this behind observed free space count as unobserved.
      max_behind_free_m: 0.1
