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
  command: 'python -m navid_training.depth --data /tmp/dataset1000 /tmp/views_train
    --out /tmp/navid_depth_v4 --cache /tmp/navid_depth_cache --every 4 --steps 2500
    --lr 2e-4 --warmup 100 --grad-weight 0.5 --uncertainty --init-onnx /tmp/m_v3/model.onnx
    --init-note ''models/navid_depth of commit d1f13d7: git show d1f13d7:models/navid_depth/model.onnx
    > /tmp/m_v3/model.onnx'' --seed 2 --val-every 500'
  data: [/tmp/dataset1000, /tmp/views_train]
  frames: {train: 44587, validation: 2326}
  steps: 2500
  every: 4
  batch: 16
  seed: 2
  lr: 0.0002
  train_time_s: 824.0
  grad_weight: 0.5
  uncertainty: true
  error_weight: 0.5
  init_onnx: /tmp/m_v3/model.onnx
  init_note: 'models/navid_depth of commit d1f13d7: git show d1f13d7:models/navid_depth/model.onnx
    > /tmp/m_v3/model.onnx'
  validation: {step: 2500, train_log_l1: 0.05992301026731729, abs_rel: 0.08000357911419008,
    delta_1_25: 0.9166236296505625, pixels: 36844252, kept_share: 0.42695699182602487,
    kept_abs_rel: 0.015805108723009886, train_time_s: 824.0}
