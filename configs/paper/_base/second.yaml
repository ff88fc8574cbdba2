# SECOND in place of CenterPoint, paper scale (the base of configs/paper/second_*.yaml):
# what SECOND changes (OpenPCDet at commit 8caccce: tools/cfgs/kitti_models/second.yaml),
# nothing else. The BEV backbone ([5, 5], [1, 2], [128, 256], up [1, 2] -> 2 x 256) and the
# post-processing budget (score 0.1, 4096 -> 500) are already the shared recipe's.
# Each recipe adds its source dataset's anchors (model.head.anchors). It names the shared
# recipe as its own base, so that its `~` remove the heatmap head's keys from it.
_base_: paper.yaml
model:
  name: second
  backbone_3d:                    # VoxelBackBone8x: 16-32-64-64, plain SubM layers 1-2-2-2, out 128
    channels: [16, 32, 64, 64]
    blocks_per_stage: [1, 2, 2, 2]
    out_channels: 128
    residual: false
  head:
    type: anchor                  # per-class anchors at 0 and pi/2, IoU assignment, residual codes
    head_channels: ~              # the heatmap head's keys of _base/paper.yaml
    gaussian_overlap: ~
    min_radius: ~
    max_objects: ~
    top_k: ~
    postprocess:
      iou_threshold: 0.01         # SECOND's class-agnostic NMS
