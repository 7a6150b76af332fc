# The simulated robot in an evaluation world, driven by its built-in expert (autopilot) for 30 s
# of sim time at twice real time, publishing its 160x120 camera, ground-truth depth, odometry, TF
# and /clock over DDS, depth_node (bundled depth model) and costmap_node (the local cost map from
# that depth), and a recorder that logs those topics to MCAP (scripts/demo prints the
# log's info and draws the recorded track and frames over the world).
# The simulator is required: when it finishes, the launch stops the recorder and exits.
env:
  # Keep the demo's DDS traffic on this machine.
  ROS_LOCALHOST_ONLY: "1"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
nodes:
  - kind: sim
    name: sim
    required: true
    params:
      world: worlds/eval/indoor_07.yaml
      seed: 3
      mode: realtime
      rate_factor: 2.0
      autopilot: true
      duration_s: 30.0
  # Monocular depth from the camera with the bundled model, and the local cost map from it.
  - kind: depth
    name: depth
    params:
      model: models/navid_depth
  - kind: costmap
    name: costmap
  - kind: record
    name: recorder
    params:
      output: demo_output/demo.mcap
      topics: [/camera/image_raw, /camera/camera_info, /sim/depth, /odom, /tf, /tf_static, /sim/pose, /clock,
               /depth/image, /depth/camera_info, /costmap, /costmap/grid, /diagnostics]
