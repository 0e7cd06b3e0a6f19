# Synthetic world, class Pedestrian (see synthetic_car.yaml).
_base_: synthetic_car.yaml
data:
  category: Pedestrian
train:
  out_dir: runs/synthetic_pedestrian
