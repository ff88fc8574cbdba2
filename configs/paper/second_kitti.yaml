# SECOND trained on KITTI, paper scale (one or more GPUs).
#
# The SECOND detector on the shared paper-scale recipe (_base/second.yaml, which names
# _base/paper.yaml), the KITTI source (_base/kitti.yaml). Anchors: OpenPCDet's KITTI Car (3.9
# x 1.6 x 1.56 m, bottom -1.78 m in the sensor frame, here +1.6 m of z-shift: -0.18),
# thresholds 0.6 / 0.45.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/second_kitti.yaml --out runs/second_kitti
_base_: [_base/second.yaml, _base/kitti.yaml]
description: SECOND, KITTI source, paper scale
model:
  head:
    anchors:
      - {name: Car, size: [3.9, 1.6, 1.56], bottom: -0.18, matched_threshold: 0.6, unmatched_threshold: 0.45}
