# The paper's tables on the simulated domains: every run (source domain x model x augmentation
# x second stage) and every table, with the paper's real-data numbers beside the simulated ones.
#
#   cornerpoint3d study list configs/studies/paper.yaml --out runs/study_paper   # the work left
#   cornerpoint3d study run configs/studies/paper.yaml --out runs/study_paper
#   cornerpoint3d study report runs/study_paper --out runs/study_paper/report
#
# Runs are the CPU recipes (configs/cpu/) plus diffs. A nuScenes-like source keeps the recipe
# and changes what the source dictates: ST3D's world rotation for nuScenes (+-0.3925 rad) and,
# for SECOND, the anchor size (the source's mean car, sim-nuscenes 4.66 x 1.95 x 1.72 m; sim-kitti
# 3.88 x 1.64 x 1.53 m; README "Simulated domains"). ROS and SN use ST3D's per-task settings
# (ROS factor ranges, SN size offsets), as the released EdgeHead configs set them (Galaxy-ZRX/EdgeHead
# at commit c2c9bb8: tools/cfgs/dataset_configs/da_*_dataset.yaml, tools/cfgs/waymo_kitti_models_edgehead/).
# A second stage is EdgeHead (configs/cpu/_base/edgehead.yaml) on the frozen first stage;
# "refine" is the ablation's control group (the same head regressing the centre).
#
# Paper numbers: AP_BEV, AP_3D, AP_CS-BEV, AP_CS-ABS of cars (KITTI target: Moderate; others:
# overall), from the tables named in each table's title.
name: paper
description: >-
  The paper's tables (main comparison, CornerPoint3D, EdgeHead ablation, alpha, CornerPoint3D
  ablation, within-domain) and this project's additions, on the simulated Waymo-, nuScenes- and
  KITTI-like domains (CPU recipes); sim-kitti val with the KITTI protocol (Moderate), sim-nuscenes
  and sim-waymo val with the overall protocol; Car, R40.
bootstrap: 500
domains:
  sim-waymo: {root: data/sim/waymo, preset: waymo, frames: 1200, seed: 0}
  sim-nuscenes: {root: data/sim/nuscenes, preset: nuscenes, frames: 1200, seed: 0}
  sim-kitti: {root: data/sim/kitti, preset: kitti, frames: 1200, seed: 0}
augmentations:
  ros-w2k: {data.augmentation.ros_range: [0.7, 0.95]}
  ros-w2n: {data.augmentation.ros_range: [0.85, 1.05]}
  ros-n2k: {data.augmentation.ros_range: [0.75, 1.0]}
  sn-w2k: {data.augmentation.sn_delta: {Car: [-0.91, -0.49, -0.26]}}
  sn-w2n: {data.augmentation.sn_delta: {Car: [-0.16, -0.15, -0.06]}}
  sn-n2k: {data.augmentation.sn_delta: {Car: [-0.75, -0.34, -0.20]}}
runs:
  # `release`: the file `study publish` writes a run to (default <run name>.pt): the six sim-waymo
  # models of `make demo` keep their names.
  # ---------------------------------------------------------------- SECOND
  second_w: {config: configs/cpu/second_sim-waymo.yaml, source: sim-waymo, release: second_sim-waymo.pt}
  second_w-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-waymo, first_stage: second_w,
                  release: second-edgehead_sim-waymo.pt}
  second_w-refine: {config: configs/cpu/second-refine_sim-waymo.yaml, source: sim-waymo, first_stage: second_w}
  second_w_ros-w2k: {config: configs/cpu/second_sim-waymo.yaml, source: sim-waymo, augmentation: ros-w2k}
  second_w_ros-w2k-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-waymo,
                          augmentation: ros-w2k, first_stage: second_w_ros-w2k}
  second_w_sn-w2k: {config: configs/cpu/second_sim-waymo.yaml, source: sim-waymo, augmentation: sn-w2k}
  second_w_sn-w2k-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-waymo,
                         augmentation: sn-w2k, first_stage: second_w_sn-w2k}
  second_w_ros-w2n: {config: configs/cpu/second_sim-waymo.yaml, source: sim-waymo, augmentation: ros-w2n}
  second_w_ros-w2n-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-waymo,
                          augmentation: ros-w2n, first_stage: second_w_ros-w2n}
  second_w_sn-w2n: {config: configs/cpu/second_sim-waymo.yaml, source: sim-waymo, augmentation: sn-w2n}
  second_w_sn-w2n-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-waymo,
                         augmentation: sn-w2n, first_stage: second_w_sn-w2n}
  second_n: {config: configs/cpu/second_sim-waymo.yaml, source: sim-nuscenes, set: &second_n
      {data.augmentation.rotation: [-0.3925, 0.3925],
       model.head.anchors: [{name: Car, size: [4.66, 1.95, 1.72], bottom: 0.0,
                             matched_threshold: 0.6, unmatched_threshold: 0.45}]}}
  second_n-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-nuscenes, set: *second_n,
                  first_stage: second_n}
  second_n-refine: {config: configs/cpu/second-refine_sim-waymo.yaml, source: sim-nuscenes, set: *second_n,
                    first_stage: second_n}
  second_n_ros-n2k: {config: configs/cpu/second_sim-waymo.yaml, source: sim-nuscenes, set: *second_n,
                     augmentation: ros-n2k}
  second_n_ros-n2k-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-nuscenes,
                          set: *second_n, augmentation: ros-n2k, first_stage: second_n_ros-n2k}
  second_n_sn-n2k: {config: configs/cpu/second_sim-waymo.yaml, source: sim-nuscenes, set: *second_n,
                    augmentation: sn-n2k}
  second_n_sn-n2k-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-nuscenes,
                         set: *second_n, augmentation: sn-n2k, first_stage: second_n_sn-n2k}
  second_k: {config: configs/cpu/second_sim-waymo.yaml, source: sim-kitti, set: &second_k
      {model.head.anchors: [{name: Car, size: [3.88, 1.64, 1.53], bottom: 0.0,
                             matched_threshold: 0.6, unmatched_threshold: 0.45}]}}
  second_k-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-kitti, set: *second_k,
                  first_stage: second_k}
  # ---------------------------------------------------------------- CenterPoint
  centerpoint_w: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo,
                  release: centerpoint_sim-waymo.pt}
  centerpoint_w-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-waymo,
                       first_stage: centerpoint_w, release: centerpoint-edgehead_sim-waymo.pt}
  centerpoint_w_ros-w2k: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo, augmentation: ros-w2k}
  centerpoint_w_ros-w2k-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-waymo,
                               augmentation: ros-w2k, first_stage: centerpoint_w_ros-w2k}
  centerpoint_w_sn-w2k: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo, augmentation: sn-w2k}
  centerpoint_w_sn-w2k-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-waymo,
                              augmentation: sn-w2k, first_stage: centerpoint_w_sn-w2k}
  centerpoint_w_ros-w2n: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo, augmentation: ros-w2n}
  centerpoint_w_ros-w2n-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-waymo,
                               augmentation: ros-w2n, first_stage: centerpoint_w_ros-w2n}
  centerpoint_w_sn-w2n: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo, augmentation: sn-w2n}
  centerpoint_w_sn-w2n-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-waymo,
                              augmentation: sn-w2n, first_stage: centerpoint_w_sn-w2n}
  centerpoint_n: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-nuscenes,
                  set: &rotation_n {data.augmentation.rotation: [-0.3925, 0.3925]}}
  centerpoint_n-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-nuscenes,
                       set: *rotation_n, first_stage: centerpoint_n}
  centerpoint_n_ros-n2k: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-nuscenes, set: *rotation_n,
                          augmentation: ros-n2k}
  centerpoint_n_ros-n2k-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-nuscenes,
                               set: *rotation_n, augmentation: ros-n2k, first_stage: centerpoint_n_ros-n2k}
  centerpoint_n_sn-n2k: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-nuscenes, set: *rotation_n,
                         augmentation: sn-n2k}
  centerpoint_n_sn-n2k-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-nuscenes,
                              set: *rotation_n, augmentation: sn-n2k, first_stage: centerpoint_n_sn-n2k}
  centerpoint_k: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-kitti}
  centerpoint_k-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-kitti,
                       first_stage: centerpoint_k}
  # ---------------------------------------------------------------- CornerPoint3D
  cornerpoint3d_w: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                    release: cornerpoint3d_sim-waymo.pt}
  cornerpoint3d_w-edge: {config: configs/cpu/cornerpoint3d-edge_sim-waymo.yaml, source: sim-waymo,
                         first_stage: cornerpoint3d_w, release: cornerpoint3d-edge_sim-waymo.pt}
  cornerpoint3d_w_ros-w2k: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                            augmentation: ros-w2k}
  cornerpoint3d_w_ros-w2k-edge: {config: configs/cpu/cornerpoint3d-edge_sim-waymo.yaml, source: sim-waymo,
                                 augmentation: ros-w2k, first_stage: cornerpoint3d_w_ros-w2k}
  cornerpoint3d_w_ros-w2n: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                            augmentation: ros-w2n}
  cornerpoint3d_w_ros-w2n-edge: {config: configs/cpu/cornerpoint3d-edge_sim-waymo.yaml, source: sim-waymo,
                                 augmentation: ros-w2n, first_stage: cornerpoint3d_w_ros-w2n}
  cornerpoint3d_n: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-nuscenes, set: *rotation_n}
  cornerpoint3d_n-edge: {config: configs/cpu/cornerpoint3d-edge_sim-waymo.yaml, source: sim-nuscenes,
                         set: *rotation_n, first_stage: cornerpoint3d_n}
  cornerpoint3d_n_ros-n2k: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-nuscenes,
                            set: *rotation_n, augmentation: ros-n2k}
  cornerpoint3d_n_ros-n2k-edge: {config: configs/cpu/cornerpoint3d-edge_sim-waymo.yaml, source: sim-nuscenes,
                                 set: *rotation_n, augmentation: ros-n2k, first_stage: cornerpoint3d_n_ros-n2k}
  # the CornerPoint3D ablation (N->K): the corner heatmap without the MSGM, the MSGM on CenterPoint
  cornerhm_n: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-nuscenes,
               set: {data.augmentation.rotation: [-0.3925, 0.3925], model.msgm: ~}}
  msgm_n: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-nuscenes,
           set: {data.augmentation.rotation: [-0.3925, 0.3925], model.msgm: {kernel_sizes: [1, 3, 5]}}}
  # ---------------------------------------------------------------- this project's additions, one by one
  # (README "CornerPoint3D: the choices the paper leaves open"); the decoding ones need no training
  cornerpoint3d_w_no-sensor-direction: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                                        set: {model.head.sensor_direction: false}}
  cornerpoint3d_w_centre-cell-only: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                                     set: {model.head.regression_radius: 0}}
  cornerpoint3d_w_no-vote: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                            test_set: {model.head.vote_radius: 0}}
  cornerpoint3d_w_heading-from-size: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                                      test_set: {model.head.yaw_from_vector: 0}}
  cornerpoint3d_w_nearest-only: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                                 test_set: {model.head.candidates: nearest_only}}
  cornerpoint3d_w_paper: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo,
                          set: {model.head.sensor_direction: false, model.head.regression_radius: 0},
                          test_set: {model.head.vote_radius: 0, model.head.yaw_from_vector: 0,
                                     model.head.candidates: nearest_only}}
  centerpoint_w_paper: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo,
                        set: {model.head.sensor_direction: false}}

tables:
  # ---------------------------------------------------------------- Table "Main comparisons"
  - name: main_w2k_second
    title: "Main comparison, SECOND, W->K (paper: Table Main comparisons)"
    target: sim-kitti
    rows: &main_second_w2k [second_w, second_w-edge, second_w_ros-w2k, second_w_ros-w2k-edge, second_w_sn-w2k,
                            second_w_sn-w2k-edge]
    baselines: {second_w-edge: second_w, second_w_ros-w2k: second_w, second_w_ros-w2k-edge: second_w_ros-w2k,
                second_w_sn-w2k: second_w, second_w_sn-w2k-edge: second_w_sn-w2k}
    paper:
      second_w: [49.2, 9.3, 19.0, 10.9]
      second_w-edge: [52.3, 10.7, 23.7, 14.7]
      second_w_ros-w2k: [73.0, 38.3, 33.7, 12.6]
      second_w_ros-w2k-edge: [76.4, 41.5, 42.9, 20.4]
      second_w_sn-w2k: [73.0, 55.5, 49.3, 20.5]
      second_w_sn-w2k-edge: [79.7, 64.2, 62.3, 34.2]
  - name: main_w2k_centerpoint
    title: "Main comparison, CenterPoint, W->K (paper: Table Main comparisons)"
    target: sim-kitti
    rows: [centerpoint_w, centerpoint_w-edge, centerpoint_w_ros-w2k, centerpoint_w_ros-w2k-edge,
           centerpoint_w_sn-w2k, centerpoint_w_sn-w2k-edge]
    baselines: {centerpoint_w-edge: centerpoint_w, centerpoint_w_ros-w2k: centerpoint_w,
                centerpoint_w_ros-w2k-edge: centerpoint_w_ros-w2k, centerpoint_w_sn-w2k: centerpoint_w,
                centerpoint_w_sn-w2k-edge: centerpoint_w_sn-w2k}
    paper:
      centerpoint_w: [51.3, 13.1, 18.2, 9.5]
      centerpoint_w-edge: [53.9, 14.5, 22.0, 13.3]
      centerpoint_w_ros-w2k: [75.1, 44.2, 41.1, 19.1]
      centerpoint_w_ros-w2k-edge: [77.3, 47.4, 46.2, 23.2]
      centerpoint_w_sn-w2k: [72.5, 56.7, 51.4, 24.9]
      centerpoint_w_sn-w2k-edge: [77.8, 63.5, 59.8, 30.1]
  - name: main_w2n_second
    title: "Main comparison, SECOND, W->N (paper: Table Main comparisons)"
    target: sim-nuscenes
    rows: [second_w, second_w-edge, second_w_ros-w2n, second_w_ros-w2n-edge, second_w_sn-w2n, second_w_sn-w2n-edge]
    baselines: {second_w-edge: second_w, second_w_ros-w2n: second_w, second_w_ros-w2n-edge: second_w_ros-w2n,
                second_w_sn-w2n: second_w, second_w_sn-w2n-edge: second_w_sn-w2n}
    paper:
      second_w: [27.8, 16.1, 15.6, 6.7]
      second_w-edge: [29.9, 18.0, 20.9, 13.0]
      second_w_ros-w2n: [26.7, 15.4, 15.8, 6.5]
      second_w_ros-w2n-edge: [28.3, 17.1, 19.9, 11.9]
      second_w_sn-w2n: [26.4, 16.4, 16.7, 8.7]
      second_w_sn-w2n-edge: [28.4, 18.6, 20.7, 13.4]
  - name: main_w2n_centerpoint
    title: "Main comparison, CenterPoint, W->N (paper: Table Main comparisons)"
    target: sim-nuscenes
    rows: [centerpoint_w, centerpoint_w-edge, centerpoint_w_ros-w2n, centerpoint_w_ros-w2n-edge,
           centerpoint_w_sn-w2n, centerpoint_w_sn-w2n-edge]
    baselines: {centerpoint_w-edge: centerpoint_w, centerpoint_w_ros-w2n: centerpoint_w,
                centerpoint_w_ros-w2n-edge: centerpoint_w_ros-w2n, centerpoint_w_sn-w2n: centerpoint_w,
                centerpoint_w_sn-w2n-edge: centerpoint_w_sn-w2n}
    paper:
      centerpoint_w: [30.4, 16.7, 19.9, 12.3]
      centerpoint_w-edge: [29.7, 17.6, 21.3, 13.8]
      centerpoint_w_ros-w2n: [28.8, 16.2, 19.5, 11.7]
      centerpoint_w_ros-w2n-edge: [29.2, 17.4, 21.3, 13.4]
      centerpoint_w_sn-w2n: [29.4, 18.0, 20.5, 12.7]
      centerpoint_w_sn-w2n-edge: [29.3, 19.2, 22.1, 18.9]
  - name: main_n2k_second
    title: "Main comparison, SECOND, N->K (paper: Table Main comparisons)"
    target: sim-kitti
    rows: [second_n, second_n-edge, second_n_ros-n2k, second_n_ros-n2k-edge, second_n_sn-n2k, second_n_sn-n2k-edge]
    baselines: {second_n-edge: second_n, second_n_ros-n2k: second_n, second_n_ros-n2k-edge: second_n_ros-n2k,
                second_n_sn-n2k: second_n, second_n_sn-n2k-edge: second_n_sn-n2k}
    paper:
      second_n: [35.7, 11.8, 16.4, 9.8]
      second_n-edge: [53.6, 15.9, 33.3, 19.6]
      second_n_ros-n2k: [43.4, 20.0, 20.2, 8.1]
      second_n_ros-n2k-edge: [52.7, 33.1, 39.9, 24.6]
      second_n_sn-n2k: [29.6, 14.3, 15.7, 8.2]
      second_n_sn-n2k-edge: [45.7, 30.4, 35.1, 23.5]
  - name: main_n2k_centerpoint
    title: "Main comparison, CenterPoint, N->K (paper: Table Main comparisons)"
    target: sim-kitti
    rows: [centerpoint_n, centerpoint_n-edge, centerpoint_n_ros-n2k, centerpoint_n_ros-n2k-edge,
           centerpoint_n_sn-n2k, centerpoint_n_sn-n2k-edge]
    baselines: {centerpoint_n-edge: centerpoint_n, centerpoint_n_ros-n2k: centerpoint_n,
                centerpoint_n_ros-n2k-edge: centerpoint_n_ros-n2k, centerpoint_n_sn-n2k: centerpoint_n,
                centerpoint_n_sn-n2k-edge: centerpoint_n_sn-n2k}
    paper:
      centerpoint_n: [34.6, 8.3, 13.1, 5.8]
      centerpoint_n-edge: [37.0, 10.4, 19.6, 11.5]
      centerpoint_n_ros-n2k: [43.8, 20.6, 27.6, 13.1]
      centerpoint_n_ros-n2k-edge: [60.3, 31.3, 43.2, 21.3]
      centerpoint_n_sn-n2k: [33.5, 18.1, 22.0, 11.6]
      centerpoint_n_sn-n2k-edge: [58.4, 34.7, 44.8, 26.8]
  # ---------------------------------------------------------------- Table "CornerPoint3D and CornerPoint3D-Edge"
  - name: cornerpoint3d_w2k
    title: "CornerPoint3D against CenterPoint, W->K (paper: Table CornerPoint3D and CornerPoint3D-Edge)"
    target: sim-kitti
    rows: [centerpoint_w, cornerpoint3d_w, centerpoint_w-edge, cornerpoint3d_w-edge, centerpoint_w_ros-w2k,
           cornerpoint3d_w_ros-w2k, centerpoint_w_ros-w2k-edge, cornerpoint3d_w_ros-w2k-edge]
    baselines: {cornerpoint3d_w: centerpoint_w, cornerpoint3d_w-edge: centerpoint_w-edge,
                cornerpoint3d_w_ros-w2k: centerpoint_w_ros-w2k, cornerpoint3d_w_ros-w2k-edge: centerpoint_w_ros-w2k-edge}
    paper:
      centerpoint_w: [51.3, 13.1, 18.2, 9.5]
      cornerpoint3d_w: [47.5, 8.4, 20.0, 11.6]
      centerpoint_w-edge: [53.9, 14.5, 22.0, 13.3]
      cornerpoint3d_w-edge: [58.9, 12.4, 28.3, 18.6]
      centerpoint_w_ros-w2k: [75.1, 44.2, 41.1, 19.1]
      cornerpoint3d_w_ros-w2k: [70.0, 29.9, 39.2, 19.3]
      centerpoint_w_ros-w2k-edge: [77.3, 47.4, 46.2, 23.2]
      cornerpoint3d_w_ros-w2k-edge: [80.7, 48.7, 50.9, 24.8]
  - name: cornerpoint3d_w2n
    title: "CornerPoint3D against CenterPoint, W->N (paper: Table CornerPoint3D and CornerPoint3D-Edge)"
    target: sim-nuscenes
    rows: [centerpoint_w, cornerpoint3d_w, centerpoint_w-edge, cornerpoint3d_w-edge, centerpoint_w_ros-w2n,
           cornerpoint3d_w_ros-w2n, centerpoint_w_ros-w2n-edge, cornerpoint3d_w_ros-w2n-edge]
    baselines: {cornerpoint3d_w: centerpoint_w, cornerpoint3d_w-edge: centerpoint_w-edge,
                cornerpoint3d_w_ros-w2n: centerpoint_w_ros-w2n, cornerpoint3d_w_ros-w2n-edge: centerpoint_w_ros-w2n-edge}
    paper:
      centerpoint_w: [30.4, 16.7, 19.9, 12.3]
      cornerpoint3d_w: [25.8, 11.6, 15.9, 9.1]
      centerpoint_w-edge: [29.7, 17.6, 21.3, 13.8]
      cornerpoint3d_w-edge: [29.8, 15.0, 21.2, 13.0]
      centerpoint_w_ros-w2n: [28.8, 16.2, 19.5, 11.7]
      cornerpoint3d_w_ros-w2n: [24.7, 10.2, 14.5, 7.7]
      centerpoint_w_ros-w2n-edge: [29.2, 17.4, 21.3, 13.4]
      cornerpoint3d_w_ros-w2n-edge: [29.7, 15.3, 21.2, 13.3]
  - name: cornerpoint3d_n2k
    title: "CornerPoint3D against CenterPoint, N->K (paper: Table CornerPoint3D and CornerPoint3D-Edge)"
    target: sim-kitti
    rows: [centerpoint_n, cornerpoint3d_n, centerpoint_n-edge, cornerpoint3d_n-edge, centerpoint_n_ros-n2k,
           cornerpoint3d_n_ros-n2k, centerpoint_n_ros-n2k-edge, cornerpoint3d_n_ros-n2k-edge]
    baselines: {cornerpoint3d_n: centerpoint_n, cornerpoint3d_n-edge: centerpoint_n-edge,
                cornerpoint3d_n_ros-n2k: centerpoint_n_ros-n2k, cornerpoint3d_n_ros-n2k-edge: centerpoint_n_ros-n2k-edge}
    paper:
      centerpoint_n: [34.6, 8.3, 13.1, 5.8]
      cornerpoint3d_n: [43.0, 12.5, 24.1, 12.9]
      centerpoint_n-edge: [37.0, 10.4, 19.6, 11.5]
      cornerpoint3d_n-edge: [49.7, 18.5, 32.5, 21.9]
      centerpoint_n_ros-n2k: [43.8, 20.6, 27.6, 13.1]
      cornerpoint3d_n_ros-n2k: [42.6, 20.1, 30.9, 19.2]
      centerpoint_n_ros-n2k-edge: [60.3, 31.3, 43.2, 21.3]
      cornerpoint3d_n_ros-n2k-edge: [65.3, 41.9, 53.2, 35.4]
  # ---------------------------------------------------------------- Table "Ablation of EdgeHead" (SECOND)
  - name: ablation_edgehead_w2k
    title: "EdgeHead ablation, SECOND, W->K: original, refine-only control, EdgeHead (paper: Table Ablation of EdgeHead)"
    target: sim-kitti
    metrics: [cs_bev, cs_abs]
    rows: [second_w, second_w-refine, second_w-edge]
    baselines: {second_w-refine: second_w, second_w-edge: second_w-refine}
    paper: {second_w: [19.0, 10.9], second_w-refine: [21.6, 12.1], second_w-edge: [23.7, 14.7]}
  - name: ablation_edgehead_w2n
    title: "EdgeHead ablation, SECOND, W->N (paper: Table Ablation of EdgeHead)"
    target: sim-nuscenes
    metrics: [cs_bev, cs_abs]
    rows: [second_w, second_w-refine, second_w-edge]
    baselines: {second_w-refine: second_w, second_w-edge: second_w-refine}
    paper: {second_w: [15.6, 6.7], second_w-refine: [18.7, 11.4], second_w-edge: [20.9, 13.0]}
  - name: ablation_edgehead_n2k
    title: "EdgeHead ablation, SECOND, N->K (paper: Table Ablation of EdgeHead)"
    target: sim-kitti
    metrics: [cs_bev, cs_abs]
    rows: [second_n, second_n-refine, second_n-edge]
    baselines: {second_n-refine: second_n, second_n-edge: second_n-refine}
    paper: {second_n: [16.4, 9.8], second_n-refine: [19.2, 10.1], second_n-edge: [33.3, 19.6]}
  # ---------------------------------------------------------------- Table "alpha" (evaluation only)
  - name: alpha_0.5_w2k
    title: "SECOND with and without EdgeHead, W->K, alpha 0.5 (paper: Table alpha)"
    target: sim-kitti
    alpha: 0.5
    metrics: [cs_bev, cs_abs]
    rows: *main_second_w2k
    baselines: &alpha_baselines {second_w-edge: second_w, second_w_ros-w2k-edge: second_w_ros-w2k,
                                 second_w_sn-w2k-edge: second_w_sn-w2k}
    paper: {second_w: [63.8, 70.5], second_w-edge: [69.0, 74.8], second_w_ros-w2k: [75.1, 75.2],
            second_w_ros-w2k-edge: [79.8, 81.6], second_w_sn-w2k: [72.8, 72.2], second_w_sn-w2k-edge: [80.0, 80.0]}
  - name: alpha_1_w2k
    title: "SECOND with and without EdgeHead, W->K, alpha 1 (paper: Table alpha)"
    target: sim-kitti
    alpha: 1.0
    metrics: [cs_bev, cs_abs]
    rows: *main_second_w2k
    baselines: *alpha_baselines
    paper: {second_w: [19.0, 10.9], second_w-edge: [23.7, 14.7], second_w_ros-w2k: [33.7, 12.6],
            second_w_ros-w2k-edge: [42.9, 20.4], second_w_sn-w2k: [49.3, 20.5], second_w_sn-w2k-edge: [62.3, 34.2]}
  - name: alpha_1.5_w2k
    title: "SECOND with and without EdgeHead, W->K, alpha 1.5 (paper: Table alpha)"
    target: sim-kitti
    alpha: 1.5
    metrics: [cs_bev, cs_abs]
    rows: *main_second_w2k
    baselines: *alpha_baselines
    paper: {second_w: [3.8, 1.0], second_w-edge: [4.8, 1.4], second_w_ros-w2k: [9.6, 1.2],
            second_w_ros-w2k-edge: [14.6, 2.3], second_w_sn-w2k: [21.8, 3.3], second_w_sn-w2k-edge: [35.8, 6.9]}
  # ---------------------------------------------------------------- Table "Ablation of CornerPoint3D" (N->K)
  - name: ablation_cornerpoint3d_n2k
    title: "CornerPoint3D ablation, N->K: CornerHM, EdgeHead, MSGM on CenterPoint (paper: Table Ablation of CornerPoint3D)"
    target: sim-kitti
    rows: [centerpoint_n, cornerhm_n, centerpoint_n-edge, msgm_n, cornerpoint3d_n, cornerpoint3d_n-edge]
    labels: {centerpoint_n: CenterPoint, cornerhm_n: "+ CornerHM", centerpoint_n-edge: "+ EdgeHead",
             msgm_n: "+ MSGM", cornerpoint3d_n: "CornerPoint3D (CornerHM + MSGM)",
             cornerpoint3d_n-edge: "CornerPoint3D-Edge"}
    baselines: {cornerhm_n: centerpoint_n, centerpoint_n-edge: centerpoint_n, msgm_n: centerpoint_n,
                cornerpoint3d_n: centerpoint_n, cornerpoint3d_n-edge: centerpoint_n}
    paper:
      centerpoint_n: [34.6, 8.3, 13.1, 5.8]
      cornerhm_n: [35.8, 6.0, 17.6, 9.7]
      centerpoint_n-edge: [37.0, 10.4, 19.6, 11.5]
      msgm_n: [40.4, 13.5, 9.7, 4.0]
      cornerpoint3d_n: [43.0, 12.5, 24.1, 12.9]
      cornerpoint3d_n-edge: [49.7, 18.5, 32.5, 21.9]
  # ---------------------------------------------------------------- Tables "Within-domain"
  - name: within_w
    title: "Within domain, W->W (paper: Tables Within-domain, SECOND and CenterPoint within-domain)"
    target: sim-waymo
    rows: [second_w, second_w-edge, centerpoint_w, centerpoint_w-edge, cornerpoint3d_w, cornerpoint3d_w-edge]
    baselines: &within_baselines_w {second_w-edge: second_w, centerpoint_w-edge: centerpoint_w,
                                    cornerpoint3d_w-edge: cornerpoint3d_w}
    paper:
      second_w: [63.1, 47.5, 47.3, 34.2]
      second_w-edge: [65.1, 51.4, 53.8, 44.1]
      centerpoint_w: [67.3, 52.5, 52.6, 41.4]
      centerpoint_w-edge: [65.4, 53.8, 56.0, 46.7]
      cornerpoint3d_w: [63.2, 46.5, 49.0, 37.9]
      cornerpoint3d_w-edge: [67.4, 53.1, 56.5, 47.2]
  - name: within_n
    title: "Within domain, N->N (paper: Tables Within-domain)"
    target: sim-nuscenes
    rows: [second_n, second_n-edge, centerpoint_n, centerpoint_n-edge, cornerpoint3d_n, cornerpoint3d_n-edge]
    baselines: {second_n-edge: second_n, centerpoint_n-edge: centerpoint_n, cornerpoint3d_n-edge: cornerpoint3d_n}
    paper:
      second_n: [43.1, 22.6, 25.9, 14.2]
      second_n-edge: [46.7, 29.7, 34.6, 25.2]
      centerpoint_n: [49.7, 30.7, 34.1, 23.2]
      centerpoint_n-edge: [48.1, 32.5, 36.9, 26.9]
      cornerpoint3d_n: [45.3, 26.8, 31.0, 21.1]
      cornerpoint3d_n-edge: [49.7, 32.4, 37.6, 28.2]
  - name: within_k
    title: "Within domain, K->K, SECOND and CenterPoint (paper: Tables SECOND and CenterPoint within-domain)"
    target: sim-kitti
    rows: [second_k, second_k-edge, centerpoint_k, centerpoint_k-edge]
    baselines: {second_k-edge: second_k, centerpoint_k-edge: centerpoint_k}
    paper:
      second_k: [84.3, 72.1, 71.4, 53.3]
      second_k-edge: [88.2, 77.5, 79.6, 66.7]
      centerpoint_k: [84.4, 73.6, 72.8, 56.8]
      centerpoint_k-edge: [84.4, 75.3, 74.7, 61.8]
  # ---------------------------------------------------------------- beyond the paper: each addition's effect
  - name: additions_w2k
    title: "This project's additions to CornerPoint3D and CenterPoint, one at a time, W->K (README)"
    target: sim-kitti
    rows: [cornerpoint3d_w, cornerpoint3d_w_no-sensor-direction, cornerpoint3d_w_centre-cell-only,
           cornerpoint3d_w_no-vote, cornerpoint3d_w_heading-from-size, cornerpoint3d_w_nearest-only,
           cornerpoint3d_w_paper, centerpoint_w, centerpoint_w_paper]
    labels: {cornerpoint3d_w: CornerPoint3D (this project), cornerpoint3d_w_no-sensor-direction: "- sensor direction",
             cornerpoint3d_w_centre-cell-only: "- 3x3 regression cells", cornerpoint3d_w_no-vote: "- voting",
             cornerpoint3d_w_heading-from-size: "- heading from the vector",
             cornerpoint3d_w_nearest-only: "- choice among all candidates",
             cornerpoint3d_w_paper: CornerPoint3D (the paper's method), centerpoint_w: CenterPoint (this project),
             centerpoint_w_paper: CenterPoint (no sensor direction)}
    baselines: {cornerpoint3d_w_no-sensor-direction: cornerpoint3d_w, cornerpoint3d_w_centre-cell-only: cornerpoint3d_w,
                cornerpoint3d_w_no-vote: cornerpoint3d_w, cornerpoint3d_w_heading-from-size: cornerpoint3d_w,
                cornerpoint3d_w_nearest-only: cornerpoint3d_w, cornerpoint3d_w_paper: cornerpoint3d_w,
                centerpoint_w_paper: centerpoint_w}
    paper:
      cornerpoint3d_w_paper: [47.5, 8.4, 20.0, 11.6]
      centerpoint_w_paper: [51.3, 13.1, 18.2, 9.5]
heatmaps:
  # the paper's heatmap figure: what each head marks, on the same target frames
  - name: heatmaps_w2k
    title: "W->K: CenterPoint's centre heatmap against CornerPoint3D's nearest-corner heatmap"
    target: sim-kitti
    runs: [centerpoint_w, cornerpoint3d_w]
    frames: 3
    labels: {centerpoint_w: CenterPoint (centre), cornerpoint3d_w: CornerPoint3D (nearest corner)}
gcs_panels:
  # the paper's Figure "Gcs": rows SECOND W->K, CenterPoint W->N, SECOND N->K (the paper's
  # third row is its point-based EdgeHead variant; here the voxel EdgeHead), columns without
  # augmentation, with ROS, with SN; each panel EdgeHead (B) against its first stage (A)
  - name: gcs_edgehead
    title: "G_cs proportion difference before and after EdgeHead (paper: Figure Gcs)"
    columns: 3
    panels:
      - [main_w2k_second, second_w-edge]
      - [main_w2k_second, second_w_ros-w2k-edge]
      - [main_w2k_second, second_w_sn-w2k-edge]
      - [main_w2n_centerpoint, centerpoint_w-edge]
      - [main_w2n_centerpoint, centerpoint_w_ros-w2n-edge]
      - [main_w2n_centerpoint, centerpoint_w_sn-w2n-edge]
      - [main_n2k_second, second_n-edge]
      - [main_n2k_second, second_n_ros-n2k-edge]
      - [main_n2k_second, second_n_sn-n2k-edge]
    labels:
      main_w2k_second/second_w-edge: "SECOND W->K"
      main_w2k_second/second_w_ros-w2k-edge: "SECOND W->K, ROS"
      main_w2k_second/second_w_sn-w2k-edge: "SECOND W->K, SN"
      main_w2n_centerpoint/centerpoint_w-edge: "CenterPoint W->N"
      main_w2n_centerpoint/centerpoint_w_ros-w2n-edge: "CenterPoint W->N, ROS"
      main_w2n_centerpoint/centerpoint_w_sn-w2n-edge: "CenterPoint W->N, SN"
      main_n2k_second/second_n-edge: "SECOND N->K"
      main_n2k_second/second_n_ros-n2k-edge: "SECOND N->K, ROS"
      main_n2k_second/second_n_sn-n2k-edge: "SECOND N->K, SN"
