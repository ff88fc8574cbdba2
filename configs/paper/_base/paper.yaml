# The paper-scale recipe all six configs/paper detectors share (one or more GPUs).
# A base fragment, not a recipe: configs/paper/MODEL_DATASET.yaml name it as their
# `_base_`, with the source dataset's fragment (_base/kitti.yaml, nuscenes.yaml,
# waymo.yaml) and, for CornerPoint3D, _base/cornerpoint3d.yaml.
#
# Data integration and training follow the released cross-domain configs
# (OpenPCDet da_* data configs, adam_onecycle): common range +-75.2 m x [-2, 4] m
# after the ground shift, voxels 0.1 x 0.1 x 0.15 m (a 1504 x 1504 x 40 grid),
# 5 points per voxel, 80k / 90k voxels (train / test), x, y, z only.
# Backbones: VoxelResBackBone8x and the Waymo CenterPoint BEV backbone
# ([5, 5] layers, strides [1, 2], [128, 256] filters, up [1, 2] -> 2 x 256), head at stride 8.
# Optimiser: Adam one-cycle, lr 3e-3 (OpenPCDet's value; the paper text says 1e-3),
# weight decay 0.01, beta1 0.95 -> 0.85, pct_start 0.4, div 10, grad clip 10, batch 4 per GPU
# (the epochs are the dataset's: OpenPCDet / the paper).
data:
  split: train
  class_names: [Car]
  point_features: 3
  max_points_per_voxel: 5
  max_voxels_train: 80000
  max_voxels_test: 90000
  augmentation:                   # world flip x/y, rotation, scaling 0.95-1.05 (no ROS/SN here)
    flip_x: true
    flip_y: true
    rotation: [-0.78539816, 0.78539816]
    scaling: [0.95, 1.05]
    shuffle_points: true
grid:
  point_range: [-75.2, -75.2, -2.0, 75.2, 75.2, 4.0]
  voxel_size: [0.1, 0.1, 0.15]
model:
  name: centerpoint
  vfe: {num_point_features: 3}
  backbone_3d:
    channels: [16, 32, 64, 128]
    blocks_per_stage: [2, 2, 2, 2]
    out_channels: 128
    residual: true
  bev_backbone:
    layer_nums: [5, 5]
    layer_strides: [1, 2]
    num_filters: [128, 256]
    upsample_strides: [1, 2]
    num_upsample_filters: [256, 256]
  head:
    type: centre_heatmap          # the heatmap marks the box centre
    head_channels: 64
    gaussian_overlap: 0.1
    min_radius: 2
    max_objects: 500
    top_k: 500
    postprocess: {score_threshold: 0.1, iou_threshold: 0.7, pre_max: 4096, post_max: 500}
train:
  batch_size_per_gpu: 4
  optimizer:
    lr: 0.003
    weight_decay: 0.01
    moms: [0.95, 0.85]
    pct_start: 0.4
    div_factor: 10.0
  grad_clip_norm: 10.0
  amp: true                       # CUDA only; ignored on the CPU
  checkpoint_every: 2000
  keep_checkpoints: 5
  log_every: 50
  seed: 0
  num_workers: 4
eval:
  split: val
  batch_size: 4
  cs_definition: paper
