# CenterPoint trained on nuScenes, paper scale (one or more GPUs).
#
# The shared paper-scale recipe (_base/paper.yaml: integration, grid, backbones, head,
# optimiser; its comments give the sources), the nuScenes source (_base/nuscenes.yaml: data,
# epochs).
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/centerpoint_nuscenes.yaml --out runs/centerpoint_nuscenes
_base_: [_base/paper.yaml, _base/nuscenes.yaml]
description: CenterPoint, nuScenes source, paper scale
