# Waymo Open Dataset as the source dataset, paper scale (a base fragment for configs/paper/*_waymo.yaml).
data:
  root: data/waymo                # OpenPCDet's converter output (waymo_processed_data/ + infos)
  format: waymo_processed
  info_file: waymo_infos_train.pkl
  sampled_interval: 2             # OpenPCDet SAMPLED_INTERVAL train 2 (ST3D)
  domain: waymo                   # ground already near z = 0: z-shift 0
  integration:
    min_points_in_box: 0
train:
  epochs: 30                      # OpenPCDet / the paper for Waymo Open Dataset
