sim:
  ros__parameters:
    world: worlds/eval/indoor_07.yaml
    seed: 1
    mode: realtime          # realtime | fast | lockstep
    rate_factor: 1.0
    camera_rate_hz: 10.0
    width: 160
    height: 120
    randomise: false
