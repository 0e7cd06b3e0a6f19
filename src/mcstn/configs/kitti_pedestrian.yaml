# MCSTN on KITTI tracking, class Pedestrian (everything else as kitti_car.yaml).
_base_: kitti_car.yaml
data:
  category: Pedestrian
train:
  out_dir: runs/kitti_pedestrian
