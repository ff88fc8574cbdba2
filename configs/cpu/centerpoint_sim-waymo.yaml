# CenterPoint on the simulated Waymo-like domain, CPU scale (2 cores).
#
# Everything but the detector and its schedule comes from the shared CPU recipe,
# configs/cpu/_base/sim-waymo.yaml, whose comments list every difference from the
# paper-scale recipe (configs/paper/centerpoint_waymo.yaml).
# Against the earlier recipe (sparse stride 8, BEV upsampling [2, 4], no sensor
# direction), sim-waymo val AP_3D went from 50.6 to 68.3 (README, "shipped checkpoints").
_base_: _base/sim-waymo.yaml
description: CenterPoint, sim-waymo source, CPU scale
model:
  name: centerpoint               # the base's centre heatmap head
train:
  iterations: 4000
