# The CPU-scale EdgeHead stage, shared by every configs/cpu/*-edge*.yaml (a base fragment, named
# after the first stage's config: `_base_: [FIRST_STAGE.yaml, _base/edgehead.yaml]`).
#
# Differences from the released head (the defaults of model.roi_head, paper scale):
# - half the pooled channels (16 per stage) and half the MLP width (128), as the CPU
#   recipe's backbones have fewer channels; still the 6 x 6 x 6 grid and stages 2, 3, 4;
# - the final NMS at 0.1 BEV IoU, the CPU recipe's (single class: cars never overlap),
#   not the released 0.01;
# - 3,000 iterations at lr 3e-3 (the released CenterPoint-EdgeHead's Waymo lr; its
#   SECOND-EdgeHead uses 3e-4 over 30 Waymo epochs, far more steps than fit here).
# The first stage is frozen (weights and BatchNorm statistics); it comes from
# train.init_from (or `train --init`), which each config names.
model:
  roi_head:
    type: edgehead
    pool_channels: 16
    fc_channels: 128
    postprocess: {iou_threshold: 0.1}
train:
  iterations: 3000
  optimizer: {lr: 0.003}
