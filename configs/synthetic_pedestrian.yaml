# MCSTN on the synthetic world, class Pedestrian (shipped `synthetic-pedestrian` weights).
#   mcstn train --config configs/synthetic_pedestrian.yaml
_base_: synthetic_car.yaml
data:
  category: Pedestrian
train:
  out_dir: runs/synthetic_pedestrian
