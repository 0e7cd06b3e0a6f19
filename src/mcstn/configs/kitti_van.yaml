# MCSTN on KITTI tracking, class Van (everything else as kitti_car.yaml).
_base_: kitti_car.yaml
data:
  category: Van
train:
  out_dir: runs/kitti_van
