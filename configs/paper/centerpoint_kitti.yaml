# CenterPoint trained on KITTI, paper scale (one or more GPUs).
#
# The shared paper-scale recipe (_base/paper.yaml: integration, grid, backbones, head,
# optimiser; its comments give the sources), the KITTI source (_base/kitti.yaml: data,
# epochs).
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/centerpoint_kitti.yaml --out runs/centerpoint_kitti
_base_: [_base/paper.yaml, _base/kitti.yaml]
description: CenterPoint, KITTI source, paper scale
