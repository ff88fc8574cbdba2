# KITTI-like domain: Velodyne HDL-64E on a station wagon in Karlsruhe (residential / city / road).
# Sources (facts only):
#  [G13] Geiger et al., "Vision meets Robotics: The KITTI Dataset", IJRR 2013: HDL-64E, 10 Hz,
#        26.8 deg vertical FOV (+2 .. -24.8), ~100k points per cycle, range 120 m; LiDAR 1.73 m
#        above the ground, camera 0.27 m ahead of it (matches Tr_velo_to_cam of the calib template).
#  [V64] Velodyne HDL-64E S2 manual: two 32-laser blocks, upper ~1/3 deg spacing, lower ~1/2 deg,
#        ~1.33 M points/s -> 2083 firings per laser per revolution at 10 Hz; accuracy < 2 cm (1 sigma).
#  [K3D] KITTI 3D object training labels (7,481 frames): Car 28,742 / Van 2,914 / Truck 1,094 /
#        Pedestrian 4,487 / Cyclist 1,627 in the camera FOV; class mean sizes (l, w, h)
#        Car 3.89/1.62/1.53, Van ~5.1/1.9/2.2, Truck ~10.1/2.6/3.3, Pedestrian 0.84/0.66/1.76,
#        Cyclist 1.76/0.60/1.74 (the anchor sizes of common detectors agree).
#  [3DT] PJLab-ADG/3DTrans docs/STATISTICAL_RESULTS.md, 28,742 KITTI Car boxes: l 3.88 +- 0.43
#        (range 2.19-6.67), w 1.63 +- 0.10, h 1.53 +- 0.14; 3.8 per frame (camera view). Wang et al.
#        CVPR 2020 (stat_norm) agree: 3.89 +- 0.44 / 1.62 +- 0.11 / 1.53 +- 0.14.
#  [FPN] frustum-pointnets mean sizes: Van 5.07/1.90/2.21 (its own class, ignored for Car by the
#        KITTI protocol), Truck its own class. Boxes exclude the side mirrors (labels.mirrors: exclude).
#  Measured here on tests/data/real/kitti_object_vis frames 000000-000002: 115-127k points,
#  ground mode at z = -1.66 .. -1.72, 1st range percentile 3.4-4.4 m (benchmarks/sim_realism.py).
name: kitti
eval_protocol: kitti
z_shift: 1.6            # ST3D/OpenPCDet data integration shift for KITTI
points_frame: sensor
camera: kitti           # the real calib of KITTI training 000001 (see sim/calib.py)
sensor:
  elevation_blocks:     # [V64] block structure; end points measured on the real frames (far returns
    - [32, 2.2, -8.3]   # top at +2.2 deg, nearest ground ring at -23.6 deg), inside the nominal +2 .. -24.8
    - [32, -8.7, -23.6]
  azimuth_steps: 2004   # measured: consecutive returns of one laser are 0.1796 deg apart in the real frames
  mount_height: 1.73    # [G13]
  max_range: 120.0      # [G13]
  min_range: 2.5
  range_noise_std: 0.02 # [V64]
  dropout: 0.02
  dropout_dark: 0.95
  dark_range: 60.0
  intensity_noise_std: 0.04
  intensity_range_decay: 0.0
  position_in_points_frame: [0.0, 0.0, 0.0]
labels:
  fov_only: true          # KITTI annotates only what the front camera sees
  max_range: 80.0
  min_points: 1
  keep_unseen_within: 70.0  # annotators used the image: objects without LiDAR points are kept up to 70 m
  dontcare: true
  mirrors: exclude
scene:
  extent: 90.0
  road_width: [7.0, 1.5]
  sidewalk_width: [1.5, 3.5]
  cross_street_prob: 0.35
  building_prob: 0.55
  building_setback: [0.5, 6.0]
  building_height: [5.0, 14.0]
  wall_prob: 0.6
  background_prob: 0.85
  street_end_prob: 0.8
  poles_per_100m: 5.0
  trees_per_100m: 8.0
  bushes_per_100m: 8.0
  ground_slope_std_deg: 0.3   # the ego car stands on the same road: only the change of slope shows
  ground_undulation: 0.04
  ground_roughness: 0.015
  objects:                # counts: whole ring; [K3D] per-frame FOV counts are the calibration target
    Car:        {shape: car,        size_mean: [3.88, 1.63, 1.53], size_std: [0.43, 0.10, 0.14], count_mean: 12.3, parked_fraction: 0.7, reflectivity: [0.05, 0.7]}
    Van:        {shape: van,        size_mean: [5.07, 1.90, 2.21], size_std: [0.45, 0.12, 0.28], count_mean: 1.1,  parked_fraction: 0.6, reflectivity: [0.1, 0.7]}
    Truck:      {shape: truck,      size_mean: [10.1, 2.59, 3.25], size_std: [2.5, 0.22, 0.45],  count_mean: 0.25, parked_fraction: 0.4, reflectivity: [0.1, 0.6]}
    Pedestrian: {shape: pedestrian, size_mean: [0.84, 0.66, 1.76], size_std: [0.23, 0.14, 0.11], count_mean: 1.4,  parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
    Cyclist:    {shape: cyclist,    size_mean: [1.76, 0.60, 1.74], size_std: [0.18, 0.12, 0.09], count_mean: 0.7,  parked_fraction: 0.0, reflectivity: [0.1, 0.5]}
