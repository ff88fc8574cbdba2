# Beyond the paper: what changing the LiDAR does to a trained model. The shipped CenterPoint and
# CornerPoint3D (trained on sim-waymo) are tested on KITTI-like targets that differ only in the
# sensor: the same 200 scenes (seed 7) seen with 32, 64 or 128 beams over the same vertical field
# of view, or from 1.5 to 2.5 m above the ground. A higher sensor keeps its data integration
# right: z_shift moves with the mount (KITTI's 1.6 m shift for its 1.73 m mount leaves the ground
# at -0.13 m; so do the others), so the sweep shows the viewpoint (density, occlusion), not a
# misplaced ground. Every target is generated on first use
# (val only: val_fraction 1), about 10 s each here.
#
#   cornerpoint3d study run configs/studies/sensor_whatif.yaml --out runs/study_whatif
#   cornerpoint3d study report runs/study_whatif --out runs/study_whatif/report
name: sensor-whatif
description: >-
  The shipped sim-waymo CenterPoint and CornerPoint3D on KITTI-like targets that differ only in
  the LiDAR (beam count, mounting height); KITTI protocol, Moderate, R40, Car.
bootstrap: 500
domains:
  sim-waymo: {root: data/sim/waymo, preset: waymo, frames: 1200, seed: 0}
  kitti-32-beams: {root: data/sim/whatif/kitti-32-beams, preset: kitti, frames: 200, seed: 7, val_fraction: 1.0,
                   set: {sensor.elevation_blocks: [[16, 2.2, -8.3], [16, -8.7, -23.6]]}}
  kitti-64-beams: {root: data/sim/whatif/kitti-64-beams, preset: kitti, frames: 200, seed: 7, val_fraction: 1.0}
  kitti-128-beams: {root: data/sim/whatif/kitti-128-beams, preset: kitti, frames: 200, seed: 7, val_fraction: 1.0,
                    set: {sensor.elevation_blocks: [[64, 2.2, -8.3], [64, -8.7, -23.6]]}}
  kitti-mount-1.5: {root: data/sim/whatif/kitti-mount-1.5, preset: kitti, frames: 200, seed: 7, val_fraction: 1.0,
                    set: {sensor.mount_height: 1.5, z_shift: 1.37}}
  kitti-mount-2.0: {root: data/sim/whatif/kitti-mount-2.0, preset: kitti, frames: 200, seed: 7, val_fraction: 1.0,
                    set: {sensor.mount_height: 2.0, z_shift: 1.87}}
  kitti-mount-2.5: {root: data/sim/whatif/kitti-mount-2.5, preset: kitti, frames: 200, seed: 7, val_fraction: 1.0,
                    set: {sensor.mount_height: 2.5, z_shift: 2.37}}
runs:
  centerpoint: {config: configs/cpu/centerpoint_sim-waymo.yaml, source: sim-waymo}
  cornerpoint3d: {config: configs/cpu/cornerpoint3d_sim-waymo.yaml, source: sim-waymo}
sweeps:
  - name: beams
    title: "W->K-like targets: AP against the LiDAR's beam count (same vertical field of view)"
    parameter: beams
    runs: [centerpoint, cornerpoint3d]
    labels: {centerpoint: CenterPoint, cornerpoint3d: CornerPoint3D}
    targets: {kitti-32-beams: 32, kitti-64-beams: 64, kitti-128-beams: 128}
  - name: mounting_height
    title: "W->K-like targets: AP against the LiDAR's mounting height (64 beams)"
    parameter: mounting height (m)
    runs: [centerpoint, cornerpoint3d]
    labels: {centerpoint: CenterPoint, cornerpoint3d: CornerPoint3D}
    targets: {kitti-mount-1.5: 1.5, kitti-64-beams: 1.73, kitti-mount-2.0: 2.0, kitti-mount-2.5: 2.5}
