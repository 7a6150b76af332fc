name: navid_depth
input:
  name: image
  width: 160
  height: 120
  resize: bilinear
  channel_order: rgb
  mean: [0.485, 0.456, 0.406]
  std: [0.229, 0.224, 0.225]
output: {name: depth, kind: metric_depth, max_depth_m: 12.0}
training:
  command: python -m navid_training.depth --data /tmp/dataset1000 --out /tmp/navid_depth_train
    --cache /tmp/navid_depth_cache --steps 3000 --seed 0
  data: [/tmp/dataset1000]
  frames: {train: 15657, validation: 841}
  steps: 3000
  batch: 16
  seed: 0
  train_time_s: 1546.3
  validation: {step: 3000, train_log_l1: 0.03989215181395411, abs_rel: 0.04721553299362343,
    delta_1_25: 0.9614774396967137, pixels: 12658141, train_time_s: 1546.3}
