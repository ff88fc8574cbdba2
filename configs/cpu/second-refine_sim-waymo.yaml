# The control group of the EdgeHead ablation (the paper's "Refine"): SECOND + the same RoI
# head as configs/cpu/second-edgehead_sim-waymo.yaml, regressing the centre instead of the
# closest vertex (one key apart).
_base_: second-edgehead_sim-waymo.yaml
description: SECOND + RoI head regressing the centre (EdgeHead ablation control), sim-waymo source, CPU scale
model:
  roi_head: {target: centre}
