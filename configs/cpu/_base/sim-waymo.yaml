# The CPU-scale recipe both configs/cpu detectors share (simulated Waymo-like source,
# 2 cores); configs/cpu/{centerpoint,cornerpoint3d}_sim-waymo.yaml name it as their
# `_base_` and set only what they change. A base fragment, not a recipe: do not train it.
#
# Differences from the paper-scale recipes (configs/paper/), all to fit a training run
# of about an hour on two CPU cores:
# - range +-38.4 m x [-2, 4] instead of +-75.2 m (far cars are few points anyway);
# - voxels 0.24 x 0.24 x 0.3 m instead of 0.1 x 0.1 x 0.15 (a 320 x 320 x 20 grid,
#   not 1504 x 1504 x 40);
# - a quarter of the channels, one block per stage;
# - sparse stride 4 (stage 4 strides z only), so the BEV features and the head are at
#   0.96 m cells, near paper scale's 0.8 m (0.1 m voxels x stride 8), and a car still
#   covers several heatmap cells;
# - two more head inputs, the unit direction from the sensor to each cell
#   (head.sensor_direction, not in the paper): which corner is the nearest depends
#   on where the sensor is, which a convolution cannot see; CenterPoint has them too,
#   so the two CPU recipes share backbone, head inputs and schedule, and differ only in
#   what the paper changes (the heatmap keypoint, the corner-to-centre head, the MSGM);
# - batch 2, a fixed number of iterations (train.iterations, set by each recipe;
#   --iterations overrides it).
# The optimiser is the paper's adam_onecycle (lr 3e-3, wd 0.01, pct_start 0.4).
data:
  root: data/sim/waymo   # made by `cornerpoint3d sim default data/sim` (see README)
  split: train
  class_names: [Car]
  point_features: 3               # x, y, z only, as the paper (intensity dropped)
  max_points_per_voxel: 5
  max_voxels_train: 40000
  max_voxels_test: 40000
  integration:                    # z-shift and FOV rule come from domain.json
    min_points_in_box: 1
  augmentation:                   # ST3D's: world flip x/y, rotation +-pi/4, scaling 0.95-1.05
    flip_x: true
    flip_y: true
    rotation: [-0.78539816, 0.78539816]
    scaling: [0.95, 1.05]
    shuffle_points: true
grid:
  point_range: [-38.4, -38.4, -2.0, 38.4, 38.4, 4.0]
  voxel_size: [0.24, 0.24, 0.3]
model:
  vfe: {num_point_features: 3}
  backbone_3d:
    channels: [8, 16, 32, 32]
    blocks_per_stage: [1, 1, 1, 1]
    out_channels: 32
    stage4_padding_z: 1           # 20 z voxels: keep depth for the final z-stride conv
    stage4_stride_xy: 1
  bev_backbone:
    layer_nums: [1, 1]
    layer_strides: [1, 2]
    num_filters: [32, 64]
    upsample_strides: [1, 2]      # both levels end at stride 4 (voxels)
    num_upsample_filters: [32, 32]
  head:
    type: centre_heatmap          # the heatmap marks the box centre
    head_channels: 32
    sensor_direction: true
    postprocess:
      iou_threshold: 0.1     # single class: cars never overlap in BEV
      score_threshold: 0.1
train:
  epochs: 20
  batch_size_per_gpu: 2
  optimizer: {lr: 0.003, weight_decay: 0.01}
  grad_clip_norm: 10.0
  checkpoint_every: 100
  keep_checkpoints: 3
  log_every: 10
  seed: 0
  num_workers: 1
eval:
  split: val
  batch_size: 2
  num_workers: 1
