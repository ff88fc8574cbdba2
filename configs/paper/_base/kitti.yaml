# KITTI as the source dataset, paper scale (a base fragment for configs/paper/*_kitti.yaml).
data:
  root: data/kitti                # KITTI object layout: training/{velodyne,label_2,calib}, ImageSets/
  domain: kitti                   # z-shift 1.6 (SHIFT_COOR), front-view (FOV) points and labels only
  integration:
    min_points_in_box: 0
train:
  epochs: 80                      # OpenPCDet / the paper for KITTI
