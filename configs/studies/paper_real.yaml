# The paper's cross-domain tables on the real datasets (paper scale: one or more GPUs per run),
# with the paper's numbers beside each row; configs/studies/paper.yaml is the same study on the
# simulated domains.
#
#   export WAYMO_ROOT=/data/waymo NUSCENES_ROOT=/data/nuscenes KITTI_ROOT=/data/kitti \
#          NUSCENES_KITTI_ROOT=/data/nuscenes_kitti       # or --root NAME=PATH for each domain
#   cornerpoint3d study list configs/studies/paper_real.yaml --out runs/study_paper_real   # the plan
#   cornerpoint3d study run configs/studies/paper_real.yaml --out runs/study_paper_real --device cuda
#   cornerpoint3d study report runs/study_paper_real --out runs/study_paper_real/report
#
# Runs are the paper-scale recipes (configs/paper/: the source dataset's data, integration and
# epochs, nuScenes' world rotation and SECOND's per-source anchors already in them) plus the
# same ROS and SN settings as paper.yaml (ST3D's per-task settings, as the released EdgeHead
# configs set them: Galaxy-ZRX/EdgeHead at commit c2c9bb8, tools/cfgs/dataset_configs/da_*_dataset.yaml).
# A second stage is EdgeHead on its frozen first stage. The sources are read in the formats the
# paper configs name (docs/data.md "Real Waymo", "Real nuScenes"); a target is a KITTI-layout
# folder with ImageSets/val.txt, so nuScenes val is written in the KITTI layout first (docs/data.md
# "Real nuScenes": as a target). The EdgeHead ablation (its refine-only control has no
# paper-scale config) and the within-domain tables are left to paper.yaml.
#
# Paper numbers: AP_BEV, AP_3D, AP_CS-BEV, AP_CS-ABS of cars (KITTI target: Moderate; nuScenes:
# overall), from the tables named in each table's title.
name: paper_real
description: >-
  The paper's cross-domain tables (main comparison, CornerPoint3D, alpha, CornerPoint3D ablation)
  on the real datasets with the paper-scale recipes: Waymo Open Dataset and nuScenes sources,
  KITTI val (KITTI protocol, Moderate) and nuScenes val (overall protocol) targets; Car, R40.
bootstrap: 500
domains:
  # the cross-domain sources, in the formats the paper configs read (docs/data.md)
  waymo: {root: '${WAYMO_ROOT}', domain: waymo}           # OpenPCDet's Waymo converter output
  nuscenes: {root: '${NUSCENES_ROOT}', domain: nuscenes}  # the nuScenes devkit dataroot
  # the targets, in the KITTI object layout with ImageSets/val.txt
  kitti: {root: '${KITTI_ROOT}', domain: kitti}
  nuscenes-kitti: {root: '${NUSCENES_KITTI_ROOT}', domain: nuscenes}  # nuScenes val written in the KITTI layout

augmentations:
  ros-w2k: {data.augmentation.ros_range: [0.7, 0.95]}
  ros-w2n: {data.augmentation.ros_range: [0.85, 1.05]}
  ros-n2k: {data.augmentation.ros_range: [0.75, 1.0]}
  sn-w2k: {data.augmentation.sn_delta: {Car: [-0.91, -0.49, -0.26]}}
  sn-w2n: {data.augmentation.sn_delta: {Car: [-0.16, -0.15, -0.06]}}
  sn-n2k: {data.augmentation.sn_delta: {Car: [-0.75, -0.34, -0.2]}}

runs:
  second_w: {config: configs/paper/second_waymo.yaml, source: waymo}
  second_w-edge: {config: configs/paper/second-edgehead_waymo.yaml, source: waymo, first_stage: second_w}
  second_w_ros-w2k: {config: configs/paper/second_waymo.yaml, source: waymo, augmentation: ros-w2k}
  second_w_ros-w2k-edge: {config: configs/paper/second-edgehead_waymo.yaml, source: waymo,
                          augmentation: ros-w2k, first_stage: second_w_ros-w2k}
  second_w_sn-w2k: {config: configs/paper/second_waymo.yaml, source: waymo, augmentation: sn-w2k}
  second_w_sn-w2k-edge: {config: configs/paper/second-edgehead_waymo.yaml, source: waymo,
                         augmentation: sn-w2k, first_stage: second_w_sn-w2k}
  second_w_ros-w2n: {config: configs/paper/second_waymo.yaml, source: waymo, augmentation: ros-w2n}
  second_w_ros-w2n-edge: {config: configs/paper/second-edgehead_waymo.yaml, source: waymo,
                          augmentation: ros-w2n, first_stage: second_w_ros-w2n}
  second_w_sn-w2n: {config: configs/paper/second_waymo.yaml, source: waymo, augmentation: sn-w2n}
  second_w_sn-w2n-edge: {config: configs/paper/second-edgehead_waymo.yaml, source: waymo,
                         augmentation: sn-w2n, first_stage: second_w_sn-w2n}
  second_n: {config: configs/paper/second_nuscenes.yaml, source: nuscenes}
  second_n-edge: {config: configs/paper/second-edgehead_nuscenes.yaml, source: nuscenes, first_stage: second_n}
  second_n_ros-n2k: {config: configs/paper/second_nuscenes.yaml, source: nuscenes, augmentation: ros-n2k}
  second_n_ros-n2k-edge: {config: configs/paper/second-edgehead_nuscenes.yaml, source: nuscenes,
                          augmentation: ros-n2k, first_stage: second_n_ros-n2k}
  second_n_sn-n2k: {config: configs/paper/second_nuscenes.yaml, source: nuscenes, augmentation: sn-n2k}
  second_n_sn-n2k-edge: {config: configs/paper/second-edgehead_nuscenes.yaml, source: nuscenes,
                         augmentation: sn-n2k, first_stage: second_n_sn-n2k}
  centerpoint_w: {config: configs/paper/centerpoint_waymo.yaml, source: waymo}
  centerpoint_w-edge: {config: configs/paper/centerpoint-edgehead_waymo.yaml, source: waymo,
                       first_stage: centerpoint_w}
  centerpoint_w_ros-w2k: {config: configs/paper/centerpoint_waymo.yaml, source: waymo, augmentation: ros-w2k}
  centerpoint_w_ros-w2k-edge: {config: configs/paper/centerpoint-edgehead_waymo.yaml, source: waymo,
                               augmentation: ros-w2k, first_stage: centerpoint_w_ros-w2k}
  centerpoint_w_sn-w2k: {config: configs/paper/centerpoint_waymo.yaml, source: waymo, augmentation: sn-w2k}
  centerpoint_w_sn-w2k-edge: {config: configs/paper/centerpoint-edgehead_waymo.yaml, source: waymo,
                              augmentation: sn-w2k, first_stage: centerpoint_w_sn-w2k}
  centerpoint_w_ros-w2n: {config: configs/paper/centerpoint_waymo.yaml, source: waymo, augmentation: ros-w2n}
  centerpoint_w_ros-w2n-edge: {config: configs/paper/centerpoint-edgehead_waymo.yaml, source: waymo,
                               augmentation: ros-w2n, first_stage: centerpoint_w_ros-w2n}
  centerpoint_w_sn-w2n: {config: configs/paper/centerpoint_waymo.yaml, source: waymo, augmentation: sn-w2n}
  centerpoint_w_sn-w2n-edge: {config: configs/paper/centerpoint-edgehead_waymo.yaml, source: waymo,
                              augmentation: sn-w2n, first_stage: centerpoint_w_sn-w2n}
  centerpoint_n: {config: configs/paper/centerpoint_nuscenes.yaml, source: nuscenes}
  centerpoint_n-edge: {config: configs/paper/centerpoint-edgehead_nuscenes.yaml, source: nuscenes,
                       first_stage: centerpoint_n}
  centerpoint_n_ros-n2k: {config: configs/paper/centerpoint_nuscenes.yaml, source: nuscenes, augmentation: ros-n2k}
  centerpoint_n_ros-n2k-edge: {config: configs/paper/centerpoint-edgehead_nuscenes.yaml, source: nuscenes,
                               augmentation: ros-n2k, first_stage: centerpoint_n_ros-n2k}
  centerpoint_n_sn-n2k: {config: configs/paper/centerpoint_nuscenes.yaml, source: nuscenes, augmentation: sn-n2k}
  centerpoint_n_sn-n2k-edge: {config: configs/paper/centerpoint-edgehead_nuscenes.yaml, source: nuscenes,
                              augmentation: sn-n2k, first_stage: centerpoint_n_sn-n2k}
  cornerpoint3d_w: {config: configs/paper/cornerpoint3d_waymo.yaml, source: waymo}
  cornerpoint3d_w-edge: {config: configs/paper/cornerpoint3d-edge_waymo.yaml, source: waymo,
                         first_stage: cornerpoint3d_w}
  cornerpoint3d_w_ros-w2k: {config: configs/paper/cornerpoint3d_waymo.yaml, source: waymo, augmentation: ros-w2k}
  cornerpoint3d_w_ros-w2k-edge: {config: configs/paper/cornerpoint3d-edge_waymo.yaml, source: waymo,
                                 augmentation: ros-w2k, first_stage: cornerpoint3d_w_ros-w2k}
  cornerpoint3d_w_ros-w2n: {config: configs/paper/cornerpoint3d_waymo.yaml, source: waymo, augmentation: ros-w2n}
  cornerpoint3d_w_ros-w2n-edge: {config: configs/paper/cornerpoint3d-edge_waymo.yaml, source: waymo,
                                 augmentation: ros-w2n, first_stage: cornerpoint3d_w_ros-w2n}
  cornerpoint3d_n: {config: configs/paper/cornerpoint3d_nuscenes.yaml, source: nuscenes}
  cornerpoint3d_n-edge: {config: configs/paper/cornerpoint3d-edge_nuscenes.yaml, source: nuscenes,
                         first_stage: cornerpoint3d_n}
  cornerpoint3d_n_ros-n2k: {config: configs/paper/cornerpoint3d_nuscenes.yaml, source: nuscenes,
                            augmentation: ros-n2k}
  cornerpoint3d_n_ros-n2k-edge: {config: configs/paper/cornerpoint3d-edge_nuscenes.yaml, source: nuscenes,
                                 augmentation: ros-n2k, first_stage: cornerpoint3d_n_ros-n2k}
  cornerhm_n: {config: configs/paper/cornerpoint3d_nuscenes.yaml, source: nuscenes, set: {model.msgm: null}}
  msgm_n: {config: configs/paper/centerpoint_nuscenes.yaml, source: nuscenes,
           set: {model.msgm: {kernel_sizes: [1, 3, 5]}}}

tables:
- name: main_w2k_second
  title: 'Main comparison, SECOND, W->K (real data; paper: Table Main comparisons)'
  target: kitti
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
  title: 'Main comparison, CenterPoint, W->K (real data; paper: Table Main comparisons)'
  target: kitti
  rows: [centerpoint_w, centerpoint_w-edge, centerpoint_w_ros-w2k, centerpoint_w_ros-w2k-edge, centerpoint_w_sn-w2k,
    centerpoint_w_sn-w2k-edge]
  baselines: {centerpoint_w-edge: centerpoint_w, centerpoint_w_ros-w2k: centerpoint_w,
              centerpoint_w_ros-w2k-edge: centerpoint_w_ros-w2k,
    centerpoint_w_sn-w2k: centerpoint_w, centerpoint_w_sn-w2k-edge: centerpoint_w_sn-w2k}
  paper:
    centerpoint_w: [51.3, 13.1, 18.2, 9.5]
    centerpoint_w-edge: [53.9, 14.5, 22.0, 13.3]
    centerpoint_w_ros-w2k: [75.1, 44.2, 41.1, 19.1]
    centerpoint_w_ros-w2k-edge: [77.3, 47.4, 46.2, 23.2]
    centerpoint_w_sn-w2k: [72.5, 56.7, 51.4, 24.9]
    centerpoint_w_sn-w2k-edge: [77.8, 63.5, 59.8, 30.1]
- name: main_w2n_second
  title: 'Main comparison, SECOND, W->N (real data; paper: Table Main comparisons)'
  target: nuscenes-kitti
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
  title: 'Main comparison, CenterPoint, W->N (real data; paper: Table Main comparisons)'
  target: nuscenes-kitti
  rows: [centerpoint_w, centerpoint_w-edge, centerpoint_w_ros-w2n, centerpoint_w_ros-w2n-edge, centerpoint_w_sn-w2n,
    centerpoint_w_sn-w2n-edge]
  baselines: {centerpoint_w-edge: centerpoint_w, centerpoint_w_ros-w2n: centerpoint_w,
              centerpoint_w_ros-w2n-edge: centerpoint_w_ros-w2n,
    centerpoint_w_sn-w2n: centerpoint_w, centerpoint_w_sn-w2n-edge: centerpoint_w_sn-w2n}
  paper:
    centerpoint_w: [30.4, 16.7, 19.9, 12.3]
    centerpoint_w-edge: [29.7, 17.6, 21.3, 13.8]
    centerpoint_w_ros-w2n: [28.8, 16.2, 19.5, 11.7]
    centerpoint_w_ros-w2n-edge: [29.2, 17.4, 21.3, 13.4]
    centerpoint_w_sn-w2n: [29.4, 18.0, 20.5, 12.7]
    centerpoint_w_sn-w2n-edge: [29.3, 19.2, 22.1, 18.9]
- name: main_n2k_second
  title: 'Main comparison, SECOND, N->K (real data; paper: Table Main comparisons)'
  target: kitti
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
  title: 'Main comparison, CenterPoint, N->K (real data; paper: Table Main comparisons)'
  target: kitti
  rows: [centerpoint_n, centerpoint_n-edge, centerpoint_n_ros-n2k, centerpoint_n_ros-n2k-edge, centerpoint_n_sn-n2k,
    centerpoint_n_sn-n2k-edge]
  baselines: {centerpoint_n-edge: centerpoint_n, centerpoint_n_ros-n2k: centerpoint_n,
              centerpoint_n_ros-n2k-edge: centerpoint_n_ros-n2k,
    centerpoint_n_sn-n2k: centerpoint_n, centerpoint_n_sn-n2k-edge: centerpoint_n_sn-n2k}
  paper:
    centerpoint_n: [34.6, 8.3, 13.1, 5.8]
    centerpoint_n-edge: [37.0, 10.4, 19.6, 11.5]
    centerpoint_n_ros-n2k: [43.8, 20.6, 27.6, 13.1]
    centerpoint_n_ros-n2k-edge: [60.3, 31.3, 43.2, 21.3]
    centerpoint_n_sn-n2k: [33.5, 18.1, 22.0, 11.6]
    centerpoint_n_sn-n2k-edge: [58.4, 34.7, 44.8, 26.8]
- name: cornerpoint3d_w2k
  title: 'CornerPoint3D against CenterPoint, W->K (real data; paper: Table CornerPoint3D and CornerPoint3D-Edge)'
  target: kitti
  rows: [centerpoint_w, cornerpoint3d_w, centerpoint_w-edge, cornerpoint3d_w-edge, centerpoint_w_ros-w2k,
    cornerpoint3d_w_ros-w2k, centerpoint_w_ros-w2k-edge, cornerpoint3d_w_ros-w2k-edge]
  baselines: {cornerpoint3d_w: centerpoint_w, cornerpoint3d_w-edge: centerpoint_w-edge,
              cornerpoint3d_w_ros-w2k: centerpoint_w_ros-w2k,
    cornerpoint3d_w_ros-w2k-edge: centerpoint_w_ros-w2k-edge}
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
  title: 'CornerPoint3D against CenterPoint, W->N (real data; paper: Table CornerPoint3D and CornerPoint3D-Edge)'
  target: nuscenes-kitti
  rows: [centerpoint_w, cornerpoint3d_w, centerpoint_w-edge, cornerpoint3d_w-edge, centerpoint_w_ros-w2n,
    cornerpoint3d_w_ros-w2n, centerpoint_w_ros-w2n-edge, cornerpoint3d_w_ros-w2n-edge]
  baselines: {cornerpoint3d_w: centerpoint_w, cornerpoint3d_w-edge: centerpoint_w-edge,
              cornerpoint3d_w_ros-w2n: centerpoint_w_ros-w2n,
    cornerpoint3d_w_ros-w2n-edge: centerpoint_w_ros-w2n-edge}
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
  title: 'CornerPoint3D against CenterPoint, N->K (real data; paper: Table CornerPoint3D and CornerPoint3D-Edge)'
  target: kitti
  rows: [centerpoint_n, cornerpoint3d_n, centerpoint_n-edge, cornerpoint3d_n-edge, centerpoint_n_ros-n2k,
    cornerpoint3d_n_ros-n2k, centerpoint_n_ros-n2k-edge, cornerpoint3d_n_ros-n2k-edge]
  baselines: {cornerpoint3d_n: centerpoint_n, cornerpoint3d_n-edge: centerpoint_n-edge,
              cornerpoint3d_n_ros-n2k: centerpoint_n_ros-n2k,
    cornerpoint3d_n_ros-n2k-edge: centerpoint_n_ros-n2k-edge}
  paper:
    centerpoint_n: [34.6, 8.3, 13.1, 5.8]
    cornerpoint3d_n: [43.0, 12.5, 24.1, 12.9]
    centerpoint_n-edge: [37.0, 10.4, 19.6, 11.5]
    cornerpoint3d_n-edge: [49.7, 18.5, 32.5, 21.9]
    centerpoint_n_ros-n2k: [43.8, 20.6, 27.6, 13.1]
    cornerpoint3d_n_ros-n2k: [42.6, 20.1, 30.9, 19.2]
    centerpoint_n_ros-n2k-edge: [60.3, 31.3, 43.2, 21.3]
    cornerpoint3d_n_ros-n2k-edge: [65.3, 41.9, 53.2, 35.4]
- name: alpha_0.5_w2k
  title: 'SECOND with and without EdgeHead, W->K, alpha 0.5 (real data; paper: Table alpha)'
  target: kitti
  alpha: 0.5
  metrics: [cs_bev, cs_abs]
  rows: *main_second_w2k
  baselines: &alpha_baselines {second_w-edge: second_w, second_w_ros-w2k-edge: second_w_ros-w2k,
                               second_w_sn-w2k-edge: second_w_sn-w2k}
  paper:
    second_w: [63.8, 70.5]
    second_w-edge: [69.0, 74.8]
    second_w_ros-w2k: [75.1, 75.2]
    second_w_ros-w2k-edge: [79.8, 81.6]
    second_w_sn-w2k: [72.8, 72.2]
    second_w_sn-w2k-edge: [80.0, 80.0]
- name: alpha_1_w2k
  title: 'SECOND with and without EdgeHead, W->K, alpha 1 (real data; paper: Table alpha)'
  target: kitti
  alpha: 1.0
  metrics: [cs_bev, cs_abs]
  rows: *main_second_w2k
  baselines: *alpha_baselines
  paper:
    second_w: [19.0, 10.9]
    second_w-edge: [23.7, 14.7]
    second_w_ros-w2k: [33.7, 12.6]
    second_w_ros-w2k-edge: [42.9, 20.4]
    second_w_sn-w2k: [49.3, 20.5]
    second_w_sn-w2k-edge: [62.3, 34.2]
- name: alpha_1.5_w2k
  title: 'SECOND with and without EdgeHead, W->K, alpha 1.5 (real data; paper: Table alpha)'
  target: kitti
  alpha: 1.5
  metrics: [cs_bev, cs_abs]
  rows: *main_second_w2k
  baselines: *alpha_baselines
  paper:
    second_w: [3.8, 1.0]
    second_w-edge: [4.8, 1.4]
    second_w_ros-w2k: [9.6, 1.2]
    second_w_ros-w2k-edge: [14.6, 2.3]
    second_w_sn-w2k: [21.8, 3.3]
    second_w_sn-w2k-edge: [35.8, 6.9]
- name: ablation_cornerpoint3d_n2k
  title: 'CornerPoint3D ablation, N->K: CornerHM, EdgeHead, MSGM on CenterPoint (real data; paper:
    Table Ablation of CornerPoint3D)'
  target: kitti
  rows: [centerpoint_n, cornerhm_n, centerpoint_n-edge, msgm_n, cornerpoint3d_n, cornerpoint3d_n-edge]
  labels: {centerpoint_n: CenterPoint, cornerhm_n: + CornerHM, centerpoint_n-edge: + EdgeHead, msgm_n: +
      MSGM, cornerpoint3d_n: CornerPoint3D (CornerHM + MSGM), cornerpoint3d_n-edge: CornerPoint3D-Edge}
  baselines: {cornerhm_n: centerpoint_n, centerpoint_n-edge: centerpoint_n, msgm_n: centerpoint_n,
    cornerpoint3d_n: centerpoint_n, cornerpoint3d_n-edge: centerpoint_n}
  paper:
    centerpoint_n: [34.6, 8.3, 13.1, 5.8]
    cornerhm_n: [35.8, 6.0, 17.6, 9.7]
    centerpoint_n-edge: [37.0, 10.4, 19.6, 11.5]
    msgm_n: [40.4, 13.5, 9.7, 4.0]
    cornerpoint3d_n: [43.0, 12.5, 24.1, 12.9]
    cornerpoint3d_n-edge: [49.7, 18.5, 32.5, 21.9]

gcs_panels:
  # the paper's Figure "Gcs": rows SECOND W->K, CenterPoint W->N, SECOND N->K (the paper's
  # third row is its point-based EdgeHead variant; here the voxel EdgeHead), columns without
  # augmentation, with ROS, with SN; each panel EdgeHead (B) against its first stage (A)
  - name: gcs_edgehead
    title: "G_cs proportion difference before and after EdgeHead (real data; paper: Figure Gcs)"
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
