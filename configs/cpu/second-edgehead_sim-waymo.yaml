# SECOND + EdgeHead on the simulated Waymo-like domain, CPU scale: the shipped SECOND
# (configs/cpu/second_sim-waymo.yaml, frozen) proposes RoIs with its proposal layer
# (NMS over all anchors: 9000 -> 512 at 0.8 while training, 1024 -> 100 at 0.7 at test,
# the defaults) and EdgeHead (configs/cpu/_base/edgehead.yaml) refines their closest vertex and yaw.
_base_: [second_sim-waymo.yaml, _base/edgehead.yaml]
description: SECOND + EdgeHead, sim-waymo source, CPU scale
model:
  name: second-edgehead
train:
  init_from: checkpoints/second_sim-waymo.pt
