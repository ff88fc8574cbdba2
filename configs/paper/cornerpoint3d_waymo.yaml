# CornerPoint3D trained on Waymo Open Dataset, paper scale (one or more GPUs).
#
# The shared paper-scale recipe (_base/paper.yaml: integration, grid, backbones, head,
# optimiser; its comments give the sources), the Waymo Open Dataset source (_base/waymo.yaml: data,
# epochs) and the CornerPoint3D detector (_base/cornerpoint3d.yaml).
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/cornerpoint3d_waymo.yaml --out runs/cornerpoint3d_waymo
_base_: [_base/paper.yaml, _base/waymo.yaml, _base/cornerpoint3d.yaml]
description: CornerPoint3D, Waymo Open Dataset source, paper scale
