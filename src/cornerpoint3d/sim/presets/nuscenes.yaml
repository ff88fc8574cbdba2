# nuScenes-like domain: Velodyne HDL-32E on the roof (Boston Seaport / Singapore), 20 Hz sweeps.
# Sources (facts only):
#  [C20] Caesar et al., "nuScenes: A multimodal dataset for autonomous driving", CVPR 2020:
#        one 32-beam spinning LiDAR, 20 Hz, ~1.4 M points/s, +10 .. -30 deg vertical FOV, 70 m range
#        quoted for annotation; labels all around the vehicle (no FOV cut).
#  [V32] Velodyne HDL-32E manual: 32 lasers, +10.67 .. -30.67 deg in 1.33 deg steps, accuracy < 2 cm.
#  Measured here on the nuScenes v1.0-mini LIDAR_TOP sweep in tests/data/real/mmdetection3d:
#        34,688 points = 32 rings x 1,084 firings; ring elevations -30.6 .. +10.6 deg.
#  LiDAR about 1.84 m above the ground; ST3D's nuScenes -> KITTI configs agree, shifting the points
#        up by 1.8 m (SHIFT_COOR [0, 0, 1.8] in tools/cfgs/da-nuscenes-kitti_models/ of CVMI-Lab/ST3D at
#        commit 8100ff4). Its nuScenes infos keep only boxes with a LiDAR or radar point
#        (pcdet/datasets/nuscenes/nuscenes_utils.py, fill_trainval_infos).
#  [3DT] PJLab-ADG/3DTrans docs/STATISTICAL_RESULTS.md, 339,949 nuScenes car boxes: l 4.63 +- 0.47,
#        w 1.96 +- 0.19, h 1.74 +- 0.25; 12.1 per frame.
#  [NAI] nuScenes annotator instructions: car covers sedans, hatchbacks, SUVs, vans and minivans
#        (pick-ups are trucks); boxes exclude the side mirrors (labels.mirrors: exclude).
#  [MM3] mmdetection3d nuScenes mean sizes: truck 6.74/2.46/2.73, bus 11.19/2.94/3.47 (own classes).
#  The car entries are a mixture (sedan, SUV, van) reproducing [3DT]; `sim stats` checks the labels.
name: nuscenes
eval_protocol: overall
z_shift: 1.8
points_frame: sensor
camera: pseudo
sensor:
  elevation_blocks:
    - [32, 10.67, -30.67]   # [V32]
  azimuth_steps: 1084       # measured on the real sweep
  mount_height: 1.84
  max_range: 80.0
  min_range: 1.5
  range_noise_std: 0.02
  dropout: 0.02
  dropout_dark: 0.3
  dark_range: 80.0
  intensity_noise_std: 0.04
  intensity_range_decay: 0.0
  position_in_points_frame: [0.0, 0.0, 0.0]
labels:
  fov_only: false
  max_range: 65.0
  min_points: 1           # like the nuScenes infos: boxes with no LiDAR point are dropped
  keep_unseen_within: 0.0
  dontcare: false
  mirrors: exclude        # [NAI]
scene:
  extent: 80.0
  road_width: [10.0, 2.5]
  sidewalk_width: [2.0, 5.0]
  cross_street_prob: 0.5
  building_prob: 0.75
  building_setback: [0.5, 6.0]
  building_height: [8.0, 30.0]
  wall_prob: 0.5
  background_prob: 0.8
  street_end_prob: 0.8
  poles_per_100m: 8.0
  trees_per_100m: 5.0
  bushes_per_100m: 3.0
  ground_slope_std_deg: 0.3   # the ego car stands on the same road: only the change of slope shows
  ground_undulation: 0.05
  ground_roughness: 0.02
  objects:                # nuScenes detection names; counts: whole ring, before label rules
    sedan:      {label: car,  shape: car,   size_mean: [4.45, 1.85, 1.55], size_std: [0.33, 0.12, 0.09], count_mean: 12.0, parked_fraction: 0.5, reflectivity: [0.05, 0.7]}
    suv:        {label: car,  shape: car,   size_mean: [4.75, 2.02, 1.80], size_std: [0.30, 0.13, 0.10], count_mean: 7.2, parked_fraction: 0.5, reflectivity: [0.05, 0.7]}
    van:        {label: car,  shape: van,   size_mean: [5.25, 2.20, 2.22], size_std: [0.40, 0.15, 0.20], count_mean: 2.6, parked_fraction: 0.5, reflectivity: [0.1, 0.7]}
    truck:      {shape: truck, size_mean: [6.74, 2.46, 2.73], size_std: [1.50, 0.25, 0.40], count_mean: 1.5, parked_fraction: 0.4, reflectivity: [0.1, 0.6]}
    bus:        {shape: truck, size_mean: [11.19, 2.94, 3.47], size_std: [1.00, 0.10, 0.20], count_mean: 0.4, parked_fraction: 0.3, reflectivity: [0.1, 0.6]}
    pedestrian: {shape: pedestrian, size_mean: [0.73, 0.67, 1.77], size_std: [0.19, 0.14, 0.18], count_mean: 8.0, parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
    bicycle:    {shape: cyclist,    size_mean: [1.72, 0.63, 1.60], size_std: [0.20, 0.12, 0.15], count_mean: 0.8, parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
