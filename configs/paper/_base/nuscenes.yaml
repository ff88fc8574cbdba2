# nuScenes as the source dataset, paper scale (a base fragment for configs/paper/*_nuscenes.yaml).
data:
  root: data/nuscenes             # the devkit dataroot (needs the `nuscenes` extra)
  format: nuscenes_devkit
  nuscenes_version: v1.0-trainval
  domain: nuscenes                # z-shift 1.8 (ST3D), one sweep (MAX_SWEEPS 1)
  integration:
    min_points_in_box: 1
  augmentation:
    rotation: [-0.3925, 0.3925]   # the other augmentations are the shared recipe's
train:
  epochs: 50                      # OpenPCDet / the paper for nuScenes
