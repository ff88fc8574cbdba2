# CornerPoint3D trained on nuScenes, paper scale (one or more GPUs).
#
# The shared paper-scale recipe (_base/paper.yaml: integration, grid, backbones, head,
# optimiser; its comments give the sources), the nuScenes source (_base/nuscenes.yaml: data,
# epochs) and the CornerPoint3D detector (_base/cornerpoint3d.yaml).
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/cornerpoint3d_nuscenes.yaml --out runs/cornerpoint3d_nuscenes
_base_: [_base/paper.yaml, _base/nuscenes.yaml, _base/cornerpoint3d.yaml]
description: CornerPoint3D, nuScenes source, paper scale
