# Waymo LiDAR-SOT benchmark, class vehicle: evaluation only, with the KITTI-trained Car model
# (data.class_mapping: vehicle -> Car). The train section is unused.
_base_: kitti_car.yaml
data:
  dataset: waymo
  root: data/waymo_sot      # placeholder: folder with benchmark/, pc/, gt_info/
  category: vehicle
  test_split: validation
train:
  out_dir: runs/waymo_vehicle
