# Waymo LiDAR-SOT benchmark, class pedestrian: evaluation only (KITTI Pedestrian model).
_base_: waymo_vehicle.yaml
data:
  category: pedestrian
train:
  out_dir: runs/waymo_pedestrian
