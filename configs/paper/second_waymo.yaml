# SECOND trained on Waymo, paper scale (one or more GPUs).
#
# The SECOND detector on the shared paper-scale recipe (_base/second.yaml, which names
# _base/paper.yaml), the Waymo source (_base/waymo.yaml). Anchors: OpenPCDet's Waymo Vehicle
# (4.7 x 2.1 x 1.7 m, bottom 0 in the vehicle frame, no z-shift), thresholds 0.55 / 0.4.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/second_waymo.yaml --out runs/second_waymo
_base_: [_base/second.yaml, _base/waymo.yaml]
description: SECOND, Waymo source, paper scale
model:
  head:
    anchors:
      - {name: Car, size: [4.7, 2.1, 1.7], bottom: 0.0, matched_threshold: 0.55, unmatched_threshold: 0.4}
