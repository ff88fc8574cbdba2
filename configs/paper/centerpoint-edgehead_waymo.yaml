# CenterPoint + EdgeHead trained on Waymo Open Dataset, paper scale (one or more GPUs): EdgeHead (_base/edgehead.yaml)
# on a trained, frozen centerpoint_waymo.yaml first stage, given with --init.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/centerpoint-edgehead_waymo.yaml --out runs/centerpoint-edgehead_waymo \
#       --init runs/centerpoint_waymo/checkpoints/iter_NNNNNNNN.pt
_base_: [centerpoint_waymo.yaml, _base/edgehead.yaml]
description: CenterPoint + EdgeHead, Waymo Open Dataset source, paper scale
model:
  name: centerpoint-edgehead
  roi_head:                       # the heatmap head's own boxes as RoIs (the released CenterPoint-EdgeHead)
    proposals: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1,
                train: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1}}
