# The closed loop through every node over DDS: the simulator in lockstep (each camera frame waits
# for the command that answers it, so the run is reproducible on any machine), depth_node
# (bundled depth model), costmap_node, planner_node (bundled policy, point goal with the paper's
# cost guidance) and controller_node, recorded to MCAP. The robot starts in an evaluation world
# and drives to a point 4 m away in `map`.
env:
  ROS_LOCALHOST_ONLY: "1"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
nodes:
  - kind: sim
    name: sim
    required: true
    params:
      world: worlds/eval/indoor_07.yaml
      start: [1.51, 4.94, 0.63]
      mode: lockstep
      cmd_vel_type: twist_stamped
      control_period_s: 0.05
      camera_rate_hz: 4.0
      lockstep_timeout_s: 1.0
      # depth, planner and recorder read the camera: none may miss the first frame.
      wait_for_image_subscribers: 3
      duration_s: 30.0
  - kind: depth
    name: depth
    params:
      model: models/navid_depth
      image_qos: reliable
      drop_frames: false
  - kind: costmap
    name: costmap
    params:
      depth_qos: reliable
      drop_frames: false
      # Wait for the odometry of each depth frame's own stamp, not the newest pose: which of
      # the two arrives first must not change the map (the run repeats byte for byte).
      pose_tolerance_s: 0.0
  - kind: planner
    name: planner
    params:
      mode: point_goal
      point_goal: [4.89, 7.04]
      point_goal_frame: map
      grid_sync: exact
      image_qos: reliable
      drop_frames: false
      publish_unguided: true
  - kind: controller
    name: controller
    params:
      answer_plans: true
      cmd_vel_type: twist_stamped
  - kind: record
    name: recorder
    params:
      output: demo_output/closed_loop.mcap
      topics: [/camera/image_raw, /camera/camera_info, /odom, /tf, /tf_static, /sim/pose, /sim/collisions, /bumper, /clock,
               /depth/image, /costmap, /costmap/grid, /plan, /plan/candidates, /plan/grid_path, /plan/diagnostics, /cmd_vel, /controller/diagnostics,
               /goal_reached, /diagnostics]
