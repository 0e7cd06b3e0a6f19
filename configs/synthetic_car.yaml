# A synthetic KITTI-format world (mcstn synth) with a budget for 2 CPU cores:
# the full model, fewer epochs and candidates, small validation.
_base_: kitti_car.yaml
data:
  root: data/synthetic      # placeholder: the folder mcstn synth wrote
  category: Car
samples:
  candidates_per_frame: 2
train:
  epochs: 6
  lr_step_epochs: 3
  workers: 0
  threads: 2
  out_dir: runs/synthetic_car
  val_tracklets: 8
  val_samples: 256
  checkpoint_every_steps: 50
  max_steps_per_epoch: 100   # at most 3200 samples per epoch (~5 min at 10 samples/s)
  log_every_s: 15.0
