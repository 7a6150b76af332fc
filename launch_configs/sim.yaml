# The simulated robot alone, in real time: drive it with any /cmd_vel publisher (a teleop node,
# `ros2 topic pub`, a navid controller) and watch /camera/image_raw, /sim/depth and /odom in rviz2
# or Foxglove. Change the world, start pose or mode in params/sim.yaml.
env:
  ROS_LOCALHOST_ONLY: "1"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
nodes:
  - kind: sim
    name: sim
    required: true
    params_file: params/sim.yaml
