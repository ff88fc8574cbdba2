# SECOND + EdgeHead trained on nuScenes, paper scale (one or more GPUs): EdgeHead (_base/edgehead.yaml)
# on a trained, frozen second_nuscenes.yaml first stage, given with --init.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/second-edgehead_nuscenes.yaml --out runs/second-edgehead_nuscenes \
#       --init runs/second_nuscenes/checkpoints/iter_NNNNNNNN.pt
_base_: [second_nuscenes.yaml, _base/edgehead.yaml]
description: SECOND + EdgeHead, nuScenes source, paper scale
model:
  name: second-edgehead
