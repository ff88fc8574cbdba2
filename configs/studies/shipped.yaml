# The six shipped sim-waymo models (checkpoints/*_sim-waymo.pt) on the paper's W->K task and
# within domain (W->W): SECOND, CenterPoint and CornerPoint3D, each with and without EdgeHead.
# With the shipped checkpoints, `study run` only tests (about 2 minutes a model here); without
# them it trains the six CPU recipes (first stages before their EdgeHead stages).
#
#   cornerpoint3d study run configs/studies/shipped.yaml --out runs/study_shipped
#   cornerpoint3d study report runs/study_shipped --out runs/study_shipped/report
#
# Paper values: Table "Main comparisons" (W->K, SECOND and CenterPoint with and without
# EdgeHead), Table "CornerPoint3D and CornerPoint3D-Edge" (W->K), Tables "Within-domain"
# (W), in the order AP_BEV, AP_3D, AP_CS-BEV, AP_CS-ABS (percent, real KITTI / Waymo).
name: shipped
description: >-
  The six shipped models, trained on sim-waymo (CPU recipes), tested on sim-kitti val (W->K,
  KITTI protocol, Moderate) and sim-waymo val (W->W, overall protocol), Car, R40.
bootstrap: 500
domains:
  sim-waymo: {root: data/sim/waymo, preset: waymo, frames: 1200, seed: 0}
  sim-kitti: {root: data/sim/kitti, preset: kitti, frames: 1200, seed: 0}
runs:
  second: {config: configs/cpu/second_sim-waymo.yaml, source: sim-waymo}
  second-edgehead: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-waymo, first_stage: second}
  centerpoint: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo}
  centerpoint-edgehead:
    {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-waymo, first_stage: centerpoint}
  cornerpoint3d: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo}
  cornerpoint3d-edge:
    {config: configs/cpu/cornerpoint3d-edge_sim-waymo.yaml, source: sim-waymo, first_stage: cornerpoint3d}
tables:
  - name: w2k_edgehead
    title: "W->K: each first stage with and without EdgeHead"
    target: sim-kitti
    rows: [second, second-edgehead, centerpoint, centerpoint-edgehead, cornerpoint3d, cornerpoint3d-edge]
    baselines: {second-edgehead: second, centerpoint-edgehead: centerpoint, cornerpoint3d-edge: cornerpoint3d}
    labels: &labels
      second: SECOND
      second-edgehead: SECOND + EdgeHead
      centerpoint: CenterPoint
      centerpoint-edgehead: CenterPoint + EdgeHead
      cornerpoint3d: CornerPoint3D
      cornerpoint3d-edge: CornerPoint3D-Edge
    paper: &paper_w2k
      second: [49.2, 9.3, 19.0, 10.9]
      second-edgehead: [52.3, 10.7, 23.7, 14.7]
      centerpoint: [51.3, 13.1, 18.2, 9.5]
      centerpoint-edgehead: [53.9, 14.5, 22.0, 13.3]
      cornerpoint3d: [47.5, 8.4, 20.0, 11.6]
      cornerpoint3d-edge: [58.9, 12.4, 28.3, 18.6]
  - name: w2k_cornerpoint3d
    title: "W->K: CornerPoint3D against CenterPoint, without and with EdgeHead"
    target: sim-kitti
    rows: [centerpoint, cornerpoint3d, centerpoint-edgehead, cornerpoint3d-edge]
    baselines: {cornerpoint3d: centerpoint, cornerpoint3d-edge: centerpoint-edgehead}
    labels: *labels
    paper:
      centerpoint: [51.3, 13.1, 18.2, 9.5]
      cornerpoint3d: [47.5, 8.4, 20.0, 11.6]
      centerpoint-edgehead: [53.9, 14.5, 22.0, 13.3]
      cornerpoint3d-edge: [58.9, 12.4, 28.3, 18.6]
  - name: w2w_edgehead
    title: "W->W (within domain): each first stage with and without EdgeHead"
    target: sim-waymo
    rows: [second, second-edgehead, centerpoint, centerpoint-edgehead, cornerpoint3d, cornerpoint3d-edge]
    baselines: {second-edgehead: second, centerpoint-edgehead: centerpoint, cornerpoint3d-edge: cornerpoint3d}
    labels: *labels
    paper:
      second: [63.1, 47.5, 47.3, 34.2]
      second-edgehead: [65.1, 51.4, 53.8, 44.1]
      centerpoint: [67.3, 52.5, 52.6, 41.4]
      centerpoint-edgehead: [65.4, 53.8, 56.0, 46.7]
      cornerpoint3d: [63.2, 46.5, 49.0, 37.9]
      cornerpoint3d-edge: [67.4, 53.1, 56.5, 47.2]
heatmaps:
  # the paper's heatmap figure: what each head marks, on the same target frames
  - name: heatmaps_w2k
    title: "W->K: CenterPoint's centre heatmap against CornerPoint3D's nearest-corner heatmap"
    target: sim-kitti
    runs: [centerpoint, cornerpoint3d]
    frames: 3
    labels: {centerpoint: CenterPoint (centre), cornerpoint3d: CornerPoint3D (nearest corner)}
