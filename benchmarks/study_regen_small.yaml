# A reduced study for benchmarks/study_regen_speed.py: five shipped Waymo-like runs (two models,
# their EdgeHead second stages, CornerPoint3D), each tested on the KITTI- and nuScenes-like val
# sets: 10 tests over 2 targets, every checkpoint under checkpoints/ (nothing trains).
name: regen_small
domains:
  sim-waymo: {root: data/sim/waymo, preset: waymo, frames: 1200, seed: 0}
  sim-nuscenes: {root: data/sim/nuscenes, preset: nuscenes, frames: 1200, seed: 0}
  sim-kitti: {root: data/sim/kitti, preset: kitti, frames: 1200, seed: 0}
runs:
  second_w: {config: configs/cpu/second_sim-waymo.yaml, source: sim-waymo}
  second_w-edge: {config: configs/cpu/second-edgehead_sim-waymo.yaml, source: sim-waymo, first_stage: second_w}
  centerpoint_w: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo}
  centerpoint_w-edge: {config: configs/cpu/centerpoint-edgehead_sim-waymo.yaml, source: sim-waymo,
                       first_stage: centerpoint_w}
  cornerpoint3d_w: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo}
tables:
  - {name: w2k, title: "W->K", target: sim-kitti,
     rows: [second_w, second_w-edge, centerpoint_w, centerpoint_w-edge, cornerpoint3d_w]}
  - {name: w2n, title: "W->N", target: sim-nuscenes,
     rows: [second_w, second_w-edge, centerpoint_w, centerpoint_w-edge, cornerpoint3d_w]}
