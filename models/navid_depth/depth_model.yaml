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
  command: 'python -m navid_training.depth --data /tmp/dataset1000 --out /tmp/navid_depth_v3
    --cache /tmp/navid_depth_cache --every 4 --steps 4000 --lr 2e-4 --warmup 100 --grad-weight
    0.5 --uncertainty --init-onnx /tmp/m3000/model.onnx --init-note ''models/navid_depth
    of commit 6eb78bd: git show 6eb78bd:models/navid_depth/model.onnx > /tmp/m3000/model.onnx''
    --seed 1 --val-every 500'
  data: [/tmp/dataset1000]
  frames: {train: 30859, validation: 1654}
  steps: 4000
  batch: 16
  seed: 1
  lr: 0.0002
  train_time_s: 2179.8
  grad_weight: 0.5
  uncertainty: true
  error_weight: 0.5
  init_onnx: /tmp/m3000/model.onnx
  init_note: 'models/navid_depth of commit 6eb78bd: git show 6eb78bd:models/navid_depth/model.onnx
    > /tmp/m3000/model.onnx'
  validation: {step: 4000, train_log_l1: 0.026890524173155426, abs_rel: 0.031944805978737854,
    delta_1_25: 0.9757741839967813, pixels: 24886881, kept_share: 0.6867640022869881,
    kept_abs_rel: 0.011763388852061872, train_time_s: 2179.8}
  every: 4
