# CornerPoint3D-Edge trained on nuScenes, paper scale (one or more GPUs): EdgeHead (_base/edgehead.yaml)
# on a trained, frozen cornerpoint3d_nuscenes.yaml first stage, given with --init.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/cornerpoint3d-edge_nuscenes.yaml --out runs/cornerpoint3d-edge_nuscenes \
#       --init runs/cornerpoint3d_nuscenes/checkpoints/iter_NNNNNNNN.pt
_base_: [cornerpoint3d_nuscenes.yaml, _base/edgehead.yaml]
description: CornerPoint3D-Edge, nuScenes source, paper scale
model:
  name: cornerpoint3d-edge
  roi_head:                       # the heatmap head's own boxes as RoIs (the released CenterPoint-EdgeHead)
    proposals: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1,
                train: {pre_max: 4096, post_max: 500, iou_threshold: 0.7, score_threshold: 0.1}}
