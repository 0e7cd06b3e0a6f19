# Stage 2 of the shipped weights, both classes: synthetic_car.yaml and
# synthetic_pedestrian.yaml build on it with their class, starting weights and test-time
# stages. Fine-tunes stage 1 (synthetic_car_base.yaml, synthetic_pedestrian_base.yaml) on the
# realistic world: real KITTI trajectories of scenes 0-18 replayed with simulated points (real ranges, layouts and speeds), plus generated streets
# labelled all around; cars with sills, rounded ends and see-through glass; a LiDAR model,
# mounting height and noise drawn per scene; point augmentation. See MODEL_CARD.md.
#   mcstn synth --out data/realistic_train --trajectories KITTI/label_02 --scenes 19 \
#       --frames 200 --seed 2 --sensor random
#   mcstn synth --out data/realistic_train --scenes 12 --first-scene 100 --frames 150 \
#       --seed 2 --sensor random --label-view all
#   mcstn train --config configs/synthetic_car.yaml   (and synthetic_pedestrian.yaml)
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
  epochs: 5
  lr: 3.0e-4
  lr_step_epochs: 2
  lr_decay: 0.3
  val_tracklets: 20
  out_dir: runs/synthetic_stage2   # each class's file names its own
