# Waymo-like domain: the top LiDAR of the Waymo Open Dataset (Phoenix / SF suburbs, wide roads).
# Sources (facts only):
#  [S20] Sun et al., "Scalability in Perception for Autonomous Driving: Waymo Open Dataset", CVPR 2020:
#        top LiDAR 64 beams, vertical FOV +2.4 .. -17.6 deg, range 75 m (truncated), 10 Hz; points and
#        boxes in the vehicle frame (origin on the ground at the rear axle, so the ground is near z = 0);
#        range images 64 x 2650; 3D labels made on the LiDAR (objects need LiDAR points to be labelled).
#  Top-LiDAR extrinsic about (1.43, 0, 2.18) m in the vehicle frame (approximate, from the calibration
#  records of the dataset; not verifiable offline here).
#  [ST3D] Waymo vehicle mean size 4.80/2.11/1.79 (l, w, h); ~160k points per frame; data integration
#        needs no z shift for Waymo.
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
  objects:
    Car:        {shape: car,        size_mean: [4.80, 2.11, 1.79], size_std: [0.50, 0.17, 0.22], count_mean: 26.0, parked_fraction: 0.5, reflectivity: [0.05, 0.7]}
    Van:        {shape: van,        size_mean: [5.40, 2.10, 2.30], size_std: [0.50, 0.15, 0.25], count_mean: 2.0,  parked_fraction: 0.5, reflectivity: [0.1, 0.7]}
    Truck:      {shape: truck,      size_mean: [9.00, 2.80, 3.40], size_std: [2.5, 0.25, 0.50],  count_mean: 1.5,  parked_fraction: 0.4, reflectivity: [0.1, 0.6]}
    Pedestrian: {shape: pedestrian, size_mean: [0.91, 0.86, 1.71], size_std: [0.20, 0.17, 0.16], count_mean: 8.0,  parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
    Cyclist:    {shape: cyclist,    size_mean: [1.78, 0.84, 1.78], size_std: [0.25, 0.15, 0.14], count_mean: 0.8,  parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
