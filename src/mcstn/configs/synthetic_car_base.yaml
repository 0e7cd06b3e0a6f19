# MCSTN on the synthetic world (mcstn synth), class Car, stage 1 of the shipped weights: the
# full release model with a training budget for 2 CPU cores (fewer steps, not a smaller
# network). Stage 2 (synthetic_car.yaml) fine-tunes it on the realistic world; see
# MODEL_CARD.md for the exact commands.
#   mcstn synth --out data/synthetic_train --scenes 16 --frames 150 --seed 1
#   mcstn train --config configs/synthetic_car.yaml
_base_: kitti_car.yaml
data:
  root: data/synthetic_train   # written by the mcstn synth command above
  category: Car
  train_split: "0-13"
  val_split: "14-15"
  test_split: "14-15"          # the demo tests on a fresh world with another seed
train:
  epochs: 8
  lr_step_epochs: 3
  workers: 0
  threads: 1                   # two classes train side by side on 2 cores
  precision: bf16              # bfloat16 autocast where the CPU has AMX/AVX512-BF16 (1.9x
                               # faster steps, same loss curve: docs/speed.md), else float32
  out_dir: runs/synthetic_car_base
  val_tracklets: 10
  val_samples: 256
  checkpoint_every_steps: 25
  max_steps_per_epoch: 110     # 3520 samples per epoch, drawn anew each epoch
  log_every_s: 30.0
