# A synthetic 640x480 camera at 30 Hz on /camera/image_raw, a recorder that logs it to MCAP, and a
# checker that verifies every frame it receives over DDS (camera and checker are image_probe
# nodes). The checker is required: when it has its 150 frames the launch stops everything and
# exits with the checker's verdict.
env:
  # Keep the demo's DDS traffic on this machine.
  ROS_LOCALHOST_ONLY: "1"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
nodes:
  - kind: probe
    name: camera
    params_file: params/camera_probe.yaml
    remap: {/probe/image: /camera/image_raw}
  - kind: probe
    name: checker
    required: true
    params:
      mode: receive
      topic: /camera/image_raw
      expected_count: 150
      duration_s: 5.0
  # Everything on /camera/image_raw goes into an MCAP log (scripts/demo prints its info).
  - kind: record
    name: recorder
    params:
      output: demo_output/demo.mcap
      topics: [/camera/image_raw]
