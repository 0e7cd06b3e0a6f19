# nuScenes, class truck (everything else as nuscenes_car.yaml).
_base_: nuscenes_car.yaml
data:
  category: truck
train:
  out_dir: runs/nuscenes_truck
