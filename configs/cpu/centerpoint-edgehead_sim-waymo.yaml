# CenterPoint + EdgeHead on the simulated Waymo-like domain, CPU scale: the shipped CenterPoint
# (configs/cpu/centerpoint_sim-waymo.yaml, frozen) proposes its own decoded boxes as RoIs (as
# the released CenterPoint-EdgeHead: score >= 0.1, NMS 0.7, at most 500, training and test),
# and EdgeHead (configs/cpu/_base/edgehead.yaml) refines their closest vertex and yaw.
_base_: [centerpoint_sim-waymo.yaml, _base/edgehead.yaml]
description: CenterPoint + EdgeHead, sim-waymo source, CPU scale
model:
  name: centerpoint-edgehead
  roi_head:
    proposals: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1,
                train: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1}}
train:
  init_from: checkpoints/centerpoint_sim-waymo.pt
