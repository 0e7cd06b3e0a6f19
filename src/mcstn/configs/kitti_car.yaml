# MCSTN on KITTI tracking, class Car: the numbers of design §1-§4 (paper + release).
# Override the data root: mcstn train --config configs/kitti_car.yaml --set data.root=/path/to/kitti/training
model:
  search_points: 1024
  template_points: 512
  cell_size: 0.3
  grid_size: 32
  cube: [4.8, 4.8, 2.4]
  point_channels: [64, 128]
  num_heads: 8
  num_stages: 2
  fusion: one_way
  correlation: multi
  dense: stages_localization
  template_update: reread
  bev_dilations: [1, 1, 2]
  legacy_clamp: false
  loss:
    deep_supervision_weight: 0.1
    offset_weight: 1.0
    z_weight: 2.0
    focal_alpha: 2.0
    focal_beta: 4.0
    yaw_unit: degrees   # the release's yaw target unit
    offset_radius: 2
data:
  dataset: kitti
  root: data/kitti/training   # placeholder: folder with velodyne/, label_02/, calib/
  category: Car
  train_split: train          # scenes 0-16
  val_split: val              # scenes 17-18 (checkpoint selection)
  test_split: test            # scenes 19-20 (never used for selection)
samples:
  candidates_per_frame: 4
  first_sigma: [0.32, 0.32, 0.22, 0.71]   # x, y, z (m), yaw (deg)
  other_sigma: [1.0, 1.0, 0.71, 2.24]
  previous_shift: [0.3, 1.5]              # U(+-m) x, y, z; U(+-deg) yaw
  min_points: 20
  max_redraws: 10
train:
  epochs: 40
  batch_size: 32
  lr: 1.0e-3
  lr_step_epochs: 6
  lr_decay: 0.2
  amp: true            # CUDA only
  precision: fp32      # the paper's recipe (float32; amp as above); bf16: docs/speed.md
  seed: 0
  workers: 4
  out_dir: runs/kitti_car
  val_tracklets: 50
  checkpoint_every_steps: 500
tracker:
  crop_scale: 1.25
  search_margin_xy: 2.0
  search_margin_z: 1.0
eval:
  iou_mode: exact
