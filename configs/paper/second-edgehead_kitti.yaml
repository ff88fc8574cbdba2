# SECOND + EdgeHead trained on KITTI, paper scale (one or more GPUs): EdgeHead (_base/edgehead.yaml)
# on a trained, frozen second_kitti.yaml first stage, given with --init.
#
#   torchrun --nproc_per_node 8 -m cornerpoint3d train configs/paper/second-edgehead_kitti.yaml --out runs/second-edgehead_kitti \
#       --init runs/second_kitti/checkpoints/iter_NNNNNNNN.pt
_base_: [second_kitti.yaml, _base/edgehead.yaml]
description: SECOND + EdgeHead, KITTI source, paper scale
model:
  name: second-edgehead
