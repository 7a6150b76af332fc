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
    /tmp/extra_drives /tmp/extra_views --out /tmp/navid_depth_v5 --cache /tmp/navid_depth_cache
    --every 4 --steps 3000 --lr 2e-4 --warmup 100 --grad-weight 0.5 --uncertainty
    --init-onnx /tmp/m_v4/model.onnx --init-note ''models/navid_depth
    of commit 8f49ea8: git show 8f49ea8:models/navid_depth/model.onnx > /tmp/m_v4/model.onnx''
    --seed 3 --val-every 500'
  data: [/tmp/dataset1000, /tmp/views_train, /tmp/extra_drives, /tmp/extra_views]
  frames: {train: 69659, validation: 3458}
  steps: 3000
  every: 4
  batch: 16
  seed: 3
  lr: 0.0002
  train_time_s: 1179.2
  grad_weight: 0.5
  uncertainty: true
  error_weight: 0.5
  init_onnx: /tmp/m_v4/model.onnx
  init_note: 'models/navid_depth of commit 8f49ea8: git show 8f49ea8:models/navid_depth/model.onnx
    > /tmp/m_v4/model.onnx'
  validation: {step: 3000, train_log_l1: 0.05794607446715236, abs_rel: 0.0750301996538113,
    delta_1_25: 0.9197776582930735, pixels: 55912317, kept_share: 0.42963388549968334,
    kept_abs_rel: 0.014660077234843184, train_time_s: 1179.2}
