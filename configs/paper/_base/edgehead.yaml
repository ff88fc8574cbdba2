# The EdgeHead stage at paper scale (a base fragment, named after the first stage's recipe:
# `_base_: [FIRST_STAGE.yaml, _base/edgehead.yaml]`). model.roi_head's defaults are the authors'
# released head (SECONDEdgeHead_corner_102: 6 x 6 x 6 grid, stages 2-4, 32 pooled channels per
# stage, 256-wide MLPs, SECOND's proposal layer, 128 RoIs per frame, final NMS 0.01); the
# schedule is the released SECOND-EdgeHead's (lr 3e-4, a fresh one-cycle; the first stage's
# epochs). The first stage is frozen and comes from `train --init FIRST_STAGE.pt`.
model:
  roi_head: {type: edgehead}
train:
  optimizer: {lr: 0.0003}
