# MCSTN on KITTI tracking, class Cyclist (everything else as kitti_car.yaml).
_base_: kitti_car.yaml
data:
  category: Cyclist
train:
  out_dir: runs/kitti_cyclist
