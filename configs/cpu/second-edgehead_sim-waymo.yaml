# SECOND + EdgeHead on the simulated Waymo-like domain, CPU scale: the shipped SECOND
# (configs/cpu/second_sim-waymo.yaml, frozen) proposes RoIs with its proposal layer
# (NMS over all anchors: 9000 -> 512 at 0.8 while training, 1024 -> 100 at 0.7 at test,
# the defaults) and EdgeHead (configs/cpu/_base/edgehead.yaml) refines their closest vertex and yaw.
# At test time the proposals must also score >= 0.1 (the released head keeps all 100): on
# sim-kitti and sim-waymo val the APs are the same to 0.1 (README), the RoIs per frame fall
# from 100 to about 21 and the two-stage model from 2.1x its first stage's time to about 1.3x.
_base_: [second_sim-waymo.yaml, _base/edgehead.yaml]
description: SECOND + EdgeHead, sim-waymo source, CPU scale
model:
  name: second-edgehead
  roi_head:
    proposals: {pre_max: 1024, post_max: 100, iou_threshold: 0.7, score_threshold: 0.1}  # at test
train:
  init_from: checkpoints/second_sim-waymo.pt
