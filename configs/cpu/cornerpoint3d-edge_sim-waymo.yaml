# CornerPoint3D-Edge on the simulated Waymo-like domain, CPU scale: EdgeHead
# (configs/cpu/_base/edgehead.yaml) on the shipped CornerPoint3D (frozen), whose decoded boxes
# are the RoIs (as CenterPoint + EdgeHead: score >= 0.1, NMS 0.7, at most 500).
_base_: [cornerpoint3d_sim-waymo.yaml, _base/edgehead.yaml]
description: CornerPoint3D-Edge, sim-waymo source, CPU scale
model:
  name: cornerpoint3d-edge
  roi_head:
    proposals: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1,
                train: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1}}
train:
  init_from: checkpoints/cornerpoint3d_sim-waymo.pt
