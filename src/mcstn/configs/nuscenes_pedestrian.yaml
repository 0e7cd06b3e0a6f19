# nuScenes, class pedestrian (everything else as nuscenes_car.yaml).
_base_: nuscenes_car.yaml
data:
  category: pedestrian
train:
  out_dir: runs/nuscenes_pedestrian
