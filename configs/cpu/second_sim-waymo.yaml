# SECOND on the simulated Waymo-like domain, CPU scale (2 cores); not trained for the README yet.
#
# Everything comes from the shared CPU recipe (configs/cpu/_base/sim-waymo.yaml), as for
# configs/cpu/centerpoint_sim-waymo.yaml, except what SECOND changes:
# - the sparse backbone has VoxelBackBone8x's shape: plain SubM layers instead of residual
#   blocks (backbone_3d.residual: false); the CPU recipe's channels, depth and stride 4 stay;
# - the anchor head in place of the centre heatmap: one Car anchor per BEV cell at yaw 0 and
#   pi/2 with the source's mean Vehicle size (sim-waymo 4.86 x 2.12 x 1.78 m, README), its
#   bottom on the ground (z 0 in the Waymo frame), IoU thresholds 0.6 / 0.45, focal / smooth-L1
#   / direction losses; the recipe's score threshold and NMS IoU (0.1, a single class) stay;
# - no sensor-direction channels (an input of the heatmap heads here, not part of SECOND).
_base_: _base/sim-waymo.yaml
description: SECOND, sim-waymo source, CPU scale
model:
  name: second
  backbone_3d: {residual: false}  # VoxelBackBone8x: SubM + BN + ReLU layers
  head:
    type: anchor
    head_channels: ~              # heatmap-head keys of the base: not SECOND's
    sensor_direction: ~
    anchors:
      - {name: Car, size: [4.86, 2.12, 1.78], bottom: 0.0, matched_threshold: 0.6, unmatched_threshold: 0.45}
train:
  iterations: 4000                # as CenterPoint's
