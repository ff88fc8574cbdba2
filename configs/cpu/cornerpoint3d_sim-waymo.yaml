# CornerPoint3D on the simulated Waymo-like domain, CPU scale (2 cores).
#
# Everything but the detector and its schedule comes from the shared CPU recipe,
# configs/cpu/_base/sim-waymo.yaml, whose comments list every difference from the
# paper-scale recipe (configs/paper/cornerpoint3d_waymo.yaml).
# Differences from configs/cpu/centerpoint_sim-waymo.yaml: the head type (nearest-corner
# heatmap), the corner-to-centre head, the MSGM, and the schedule. With a stride-8 backbone
# (BEV features at 1.92 m cells) the corner head's yaw erred by a median 6.9 degrees
# at the ground-truth corner cells on sim-waymo val (CenterPoint's centre cells: 4.4),
# and a box built from its corner needs about 3 degrees for BEV IoU 0.87: 5 degrees
# alone bring it to 0.79. See the README's results table for what each change gave.
# The regression targets cover the 3x3 cells around each corner cell
# (head.regression_radius, default 1 for the corner heatmap).
_base_: _base/sim-waymo.yaml
description: CornerPoint3D, sim-waymo source, CPU scale
model:
  name: cornerpoint3d
  head: {type: corner_heatmap}    # nearest-corner heatmap + corner-to-centre head
  msgm: {kernel_sizes: [1, 3, 5]} # the multi-scale gated module (64 channels here)
train:
  # 6,000 iterations (12 epochs of the 1,000 training frames), not CenterPoint's 4,000.
  # At 4,000 the corner head was under-fitted (AP_3D 38.3 on 200 training frames, 40.8
  # on val: no over-fitting yet); 6,000 gave 56.3 on sim-waymo val against 42.1 (README).
  iterations: 6000
