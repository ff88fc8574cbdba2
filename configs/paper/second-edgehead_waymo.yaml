# SECOND + EdgeHead trained on Waymo Open Dataset, paper scale (one or more GPUs): EdgeHead (_base/edgehead.yaml)
# on a trained, frozen second_waymo.yaml first stage, given with --init.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/second-edgehead_waymo.yaml --out runs/second-edgehead_waymo \
#       --init runs/second_waymo/checkpoints/iter_NNNNNNNN.pt
_base_: [second_waymo.yaml, _base/edgehead.yaml]
description: SECOND + EdgeHead, Waymo Open Dataset source, paper scale
model:
  name: second-edgehead
