# nuScenes, class bicycle (everything else as nuscenes_car.yaml).
_base_: nuscenes_car.yaml
data:
  category: bicycle
train:
  out_dir: runs/nuscenes_bicycle
