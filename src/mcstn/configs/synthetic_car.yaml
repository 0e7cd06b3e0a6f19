# MCSTN, class Car: the config of the shipped `synthetic-car` weights (stage 2). Fine-tunes
# stage 1 (synthetic_car_base.yaml) on the realistic world: real KITTI trajectories of scenes
# 0-18 replayed with simulated points (real ranges, layouts and speeds), plus generated streets
# labelled all around; cars with sills, rounded ends and see-through glass; a LiDAR model,
# mounting height and noise drawn per scene; point augmentation. See MODEL_CARD.md.
#   mcstn synth --out data/realistic_train --trajectories KITTI/label_02 --scenes 19 \
#       --frames 200 --seed 2 --sensor random
#   mcstn synth --out data/realistic_train --scenes 12 --first-scene 100 --frames 150 \
#       --seed 2 --sensor random --label-view all
#   mcstn train --config configs/synthetic_car.yaml
_base_: synthetic_car_base.yaml
data:
  root: data/realistic_train
  train_split: "0-16,100-111"   # replayed KITTI training scenes + generated streets
  val_split: "17-18"            # replayed KITTI validation scenes (checkpoint selection)
  test_split: "17-18"           # tested on fresh worlds and real scans, never selected on
samples:
  augment:
    enabled: true
    dropout: 0.3
    jitter: 0.02
    scale: 0.05
    ground_shift: 0.1
train:
  init_weights: runs/synthetic_car_base/best.pt
  epochs: 5
  lr: 3.0e-4
  lr_step_epochs: 2
  lr_decay: 0.3
  out_dir: runs/synthetic_car
  val_tracklets: 20
tracker:
  # test-time settings of the shipped weights (docs/real-lidar.md): first-frame calibration
  # for cars whose first box holds >= 40 points, the score below which a frame is lost, and
  # registration beside the network (design §3.6: a frame scoring below 0.4 takes
  # registration's box; cars of < 20 first-box points compare the two every frame), and
  # refinement by the first scan's points for cars whose first box holds >= 20 (design §3.7),
  # all chosen on the simulator's validation worlds
  calibration: true
  calibration_min_points: 40
  lost_score: 0.59
  registration_below_score: 0.4
  registration_compare_points: 20
  refinement_min_points: 20
  # the height prior (design §3.9): a box rises or falls by at most 0.01 m a frame plus 3 %
  # of the ground distance it moved; chosen on the simulator's validation worlds
  climb_step_m: 0.01
  climb_grade: 0.03
