# NoMaD (Sridhar et al., 2024) as published, for weights converted with
#   python3 tools/convert_nomad.py nomad.pth models/nomad/model.safetensors
# The weights are not shipped. NoMaD's deployment scales a waypoint unit by max_v / rate; this
# file uses navid's robot (0.5 m/s at 4 Hz): change metric_waypoint_spacing_m for yours.
name: nomad
image_size: [96, 96]
context_size: 3
trajectory_length: 8
encoder: {kind: efficientnet_b0}
d_model: 256
heads: 4
layers: 4
ff_dim: 1024
groups: 8
unet: {step_embed_dim: 256, down_dims: [64, 128, 256], kernel_size: 3}
action_stats: {min: [-2.5, -4.0], max: [5.0, 4.0]}
metric_waypoint_spacing_m: 0.125
normalisation: {mean: [0.485, 0.456, 0.406], std: [0.229, 0.224, 0.225]}
