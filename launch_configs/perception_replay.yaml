# The bundled episode's first 20 s through depth_node (bundled model, from the log's compressed
# camera images) and costmap_node, replayed in lockstep (each camera frame waits for the cost grid
# stamped like it, so no frame is lost), with a recorder keeping depth and maps. The replay is
# required: when it finishes, the launch stops the rest. scripts/perception_replay runs this and
# draws the map; tests/perception_replay.rs does the same and scores it.
env:
  ROS_LOCALHOST_ONLY: "1"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
nodes:
  - kind: record
    name: recorder
    params:
      output: demo_output/perception_replay.mcap
      topics: [/depth/image, /depth/camera_info, /odom, /tf_static, /costmap, /costmap/grid, /diagnostics]
  - kind: depth
    name: depth
    params:
      model: models/navid_depth
      image_transport: compressed
      image_qos: reliable
      drop_frames: false
  - kind: costmap
    name: costmap
    params:
      depth_qos: reliable
      drop_frames: false
      # Each depth frame waits for its own odometry: the map does not depend on arrival order.
      pose_tolerance_s: 0.0
  - kind: replay
    name: replay
    required: true
    params:
      bag: bags/sim_indoor_episode.mcap
      duration_s: 20.0
      wait_for_subscribers_s: 15.0
      lockstep_timeout_s: 15.0
      topics: [/camera/image_raw/compressed, /camera/camera_info, /odom, /tf, /tf_static]
      lockstep_inputs: [/camera/image_raw/compressed]
      lockstep_outputs: [/costmap/grid]
