# Waymo-like domain: the top LiDAR of the Waymo Open Dataset (Phoenix / SF suburbs, wide roads).
# Sources (facts only):
#  [S20] Sun et al., "Scalability in Perception for Autonomous Driving: Waymo Open Dataset", CVPR 2020:
#        top LiDAR 64 beams, vertical FOV +2.4 .. -17.6 deg, range 75 m (truncated), 10 Hz; points and
#        boxes in the vehicle frame (origin on the ground at the rear axle, so the ground is near z = 0);
#        range images 64 x 2650; 3D labels made on the LiDAR (objects need LiDAR points to be labelled).
#  Top-LiDAR extrinsic about (1.43, 0, 2.18) m in the vehicle frame (approximate, from the calibration
#  records of the dataset; not verifiable offline here).
#  [ST3D] Yang et al., "ST3D: Self-training for Unsupervised Domain Adaptation on 3D Object Detection",
#        CVPR 2021: ~160k points per frame; its Waymo data configs (CVMI-Lab/ST3D at commit 8100ff4,
#        tools/cfgs/dataset_configs/da_waymo_dataset.yaml) shift nothing: no z shift for Waymo.
#  [3DT] PJLab-ADG/3DTrans docs/STATISTICAL_RESULTS.md, 4.78 M Waymo Vehicle boxes: l 4.80 +- 1.16
#        (median 4.63), w 2.10 +- 0.30 (median 2.08), h 1.78 +- 0.41 (median 1.69); 30.2 per frame.
#  [WLS] Waymo labelling specification: Vehicle is every vehicle (cars, vans, pick-ups, trucks, buses,
#        motorcycles...), and its box includes the side mirrors (labels.mirrors: include).
#  The Vehicle entries below are a mixture of vehicle types whose weights (count_mean) and sizes
#  reproduce [3DT]'s mean, spread and median; `cornerpoint3d sim stats` checks the generated labels.
name: waymo
eval_protocol: overall
z_shift: 0.0
points_frame: vehicle_ground
camera: pseudo
sensor:
  elevation_blocks:
    - [64, 2.4, -17.6]      # [S20]
  azimuth_steps: 2650       # [S20] range-image width
  mount_height: 2.184
  max_range: 75.0           # [S20]
  min_range: 2.0
  range_noise_std: 0.02
  dropout: 0.02
  dropout_dark: 0.3
  dark_range: 75.0
  intensity_noise_std: 0.04
  intensity_range_decay: 0.0
  position_in_points_frame: [1.43, 0.0, 2.184]
labels:
  fov_only: false
  max_range: 75.0
  min_points: 1             # LiDAR annotators: no points, no label
  keep_unseen_within: 0.0
  dontcare: false
  mirrors: include          # [WLS]
scene:
  extent: 80.0
  road_width: [14.0, 4.0]
  sidewalk_width: [2.0, 6.0]
  cross_street_prob: 0.5
  building_prob: 0.45
  building_setback: [3.0, 15.0]
  building_height: [4.0, 12.0]
  wall_prob: 0.5
  background_prob: 0.85
  street_end_prob: 0.8
  poles_per_100m: 6.0
  trees_per_100m: 5.0
  bushes_per_100m: 6.0
  ground_slope_std_deg: 0.3   # the ego car stands on the same road: only the change of slope shows
  ground_undulation: 0.05
  ground_roughness: 0.015
  objects:                  # label sizes include the mirrors ([WLS]); counts: whole ring, before label rules
    car:        {label: Vehicle, shape: car,   size_mean: [4.45, 2.05, 1.58], size_std: [0.33, 0.14, 0.09], count_mean: 23.4, parked_fraction: 0.5, reflectivity: [0.05, 0.7]}
    suv:        {label: Vehicle, shape: car,   size_mean: [4.80, 2.17, 1.82], size_std: [0.30, 0.14, 0.10], count_mean: 9.8,  parked_fraction: 0.5, reflectivity: [0.05, 0.7]}
    van:        {label: Vehicle, shape: van,   size_mean: [5.20, 2.22, 2.10], size_std: [0.35, 0.10, 0.18], count_mean: 3.4,  parked_fraction: 0.5, reflectivity: [0.1, 0.7]}
    pickup:     {label: Vehicle, shape: car,   size_mean: [5.60, 2.27, 1.92], size_std: [0.35, 0.10, 0.10], count_mean: 2.5,  parked_fraction: 0.5, reflectivity: [0.1, 0.7]}
    truck:      {label: Vehicle, shape: truck, size_mean: [8.30, 2.60, 3.20], size_std: [1.40, 0.15, 0.35], count_mean: 1.25, parked_fraction: 0.4, reflectivity: [0.1, 0.6]}
    bus:        {label: Vehicle, shape: truck, size_mean: [12.0, 2.90, 3.25], size_std: [1.00, 0.10, 0.20], count_mean: 0.5,  parked_fraction: 0.3, reflectivity: [0.1, 0.6]}
    motorcycle: {label: Vehicle, shape: cyclist, size_mean: [2.15, 0.95, 1.45], size_std: [0.20, 0.12, 0.12], count_mean: 1.5, parked_fraction: 0.0, reflectivity: [0.1, 0.6]}
    Pedestrian: {shape: pedestrian, size_mean: [0.91, 0.86, 1.71], size_std: [0.20, 0.17, 0.16], count_mean: 8.0,  parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
    Cyclist:    {shape: cyclist,    size_mean: [1.78, 0.84, 1.78], size_std: [0.25, 0.15, 0.14], count_mean: 0.8,  parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
