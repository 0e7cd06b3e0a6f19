# MCSTN on the synthetic world, class Pedestrian: stage 1 of the shipped weights.
#   mcstn train --config configs/synthetic_pedestrian_base.yaml
_base_: synthetic_car_base.yaml
data:
  category: Pedestrian
train:
  out_dir: runs/synthetic_pedestrian_base
