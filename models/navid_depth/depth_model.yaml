name: navid_depth
input:
  name: image
  width: 160
  height: 120
  resize: bilinear
  channel_order: rgb
  mean: [0.485, 0.456, 0.406]
  std: [0.229, 0.224, 0.225]
output:
  name: depth
  kind: metric_depth
  max_depth_m: 12.0
  uncertainty: {name: uncertainty, kind: log_abs_error}
training:
  command: 'python -m navid_training.depth --data /tmp/dataset1000 --out /tmp/navid_depth_unc2
    --cache /tmp/navid_depth_cache --steps 3000 --lr 3e-4 --warmup 100 --grad-weight
    0.5 --uncertainty --init-onnx /tmp/navid_depth_v1/model.onnx --init-note ''models/navid_depth
    of commit a08040b: git show a08040b:models/navid_depth/model.onnx > /tmp/navid_depth_v1/model.onnx''
    --seed 0 --val-every 250'
  data: [/tmp/dataset1000]
  frames: {train: 15657, validation: 841}
  steps: 3000
  batch: 16
  seed: 0
  lr: 0.0003
  train_time_s: 773.8
  grad_weight: 0.5
  uncertainty: true
  error_weight: 0.5
  init_onnx: /tmp/navid_depth_v1/model.onnx
  init_note: 'models/navid_depth of commit a08040b: git show a08040b:models/navid_depth/model.onnx
    > /tmp/navid_depth_v1/model.onnx'
  validation: {step: 3000, train_log_l1: 0.031242431700229646, abs_rel: 0.03758993371557038,
    delta_1_25: 0.9704633563490879, pixels: 12658141, kept_share: 0.5895355408033455,
    kept_abs_rel: 0.01296274164604348, train_time_s: 773.8}
