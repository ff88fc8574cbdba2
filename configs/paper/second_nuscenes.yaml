# SECOND trained on nuScenes, paper scale (one or more GPUs).
#
# The SECOND detector on the shared paper-scale recipe (_base/second.yaml, which names
# _base/paper.yaml), the nuScenes source (_base/nuscenes.yaml). Anchors: the nuScenes car's
# mean size (4.63 x 1.97 x 1.74 m), bottom on the ground (1.84 m below the sensor, here +1.8 m
# of z-shift: -0.04), thresholds 0.6 / 0.45.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/second_nuscenes.yaml --out runs/second_nuscenes
_base_: [_base/second.yaml, _base/nuscenes.yaml]
description: SECOND, nuScenes source, paper scale
model:
  head:
    anchors:
      - {name: Car, size: [4.63, 1.97, 1.74], bottom: -0.04, matched_threshold: 0.6, unmatched_threshold: 0.45}
