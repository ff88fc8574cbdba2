# CenterPoint trained on Waymo Open Dataset, paper scale (one or more GPUs).
#
# The shared paper-scale recipe (_base/paper.yaml: integration, grid, backbones, head,
# optimiser; its comments give the sources), the Waymo Open Dataset source (_base/waymo.yaml: data,
# epochs).
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/centerpoint_waymo.yaml --out runs/centerpoint_waymo
_base_: [_base/paper.yaml, _base/waymo.yaml]
description: CenterPoint, Waymo Open Dataset source, paper scale
