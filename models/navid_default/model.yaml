name: navid_default
image_size: [96, 96]
context_size: 3
trajectory_length: 8
encoder:
  kind: small_cnn
  widths: [16, 32, 64, 128]
d_model: 128
heads: 4
layers: 3
ff_dim: 512
groups: 8
unet:
  step_embed_dim: 128
  down_dims: [32, 64, 128]
  kernel_size: 3
action_stats:
  min: [-2.5, -4.0]
  max: [5.0, 4.0]
metric_waypoint_spacing_m: 0.1
waypoint_labels: path
normalisation:
  mean: [0.485, 0.456, 0.406]
  std: [0.229, 0.224, 0.225]
frame_rate_hz: 4.0
point_goal: {hidden: 64, range_m: 10.0}
training:
  command: python -m navid_training.train --data /tmp/dataset1000 --out /tmp/navid_turn_train
    --cache /tmp/navid_cache --steps 3000 --warmup 200 --seed 0 --init ../models/navid_default
    --name navid_default --waypoints path --turn-share 0.3 --checkpoint-every 500
    --val-every 500
  data: [/tmp/dataset1000]
  logs: {train: 949, validation: 51}
  steps: 3000
  batch: 64
  seed: 0
  train_time_s: 4892.2
  validation: {step: 3000, train_diffusion: 0.01729289459437132, train_distance: 13.883535407543182,
    val_diffusion: 0.014730106922797859, val_distance: 14.432959020137787, lr: 0.0,
    train_time_s: 4892.2}
