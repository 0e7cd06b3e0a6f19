# Stage 3 of the shipped `synthetic-car` weights: stage 2b (synthetic_car_normalised.yaml:
# stage 2 continued with size normalisation) fine-tuned on
# the realistic world's simulated pairs mixed with real pairs cut from the parked cars that
# `mcstn mine` finds in KITTI odometry 00 (design §4.5). The mined objects are split by
# object: 30 % are held out, and each epoch (the starting weights as epoch 0) is validated on
# the simulator's validation worlds and the held-out real objects together, the real set
# counted as one world. See MODEL_CARD.md.
#   mcstn mine --scans KITTI_ODOMETRY_00/scans --poses KITTI_ODOMETRY_00/poses.txt \
#       --out data/mined_kitti00 --scan-files link
#   mcstn train --config configs/synthetic_car_normalised.yaml
#   mcstn train --config configs/synthetic_car_mined.yaml
_base_: synthetic_car.yaml
model:
  reference_length: 3.9      # metres: size normalisation (design §1.1), as stage 2b
real_pairs:
  root: data/mined_kitti00
  fraction: 0.5              # real share of each epoch's samples (chosen on validation:
                             # 0, 0.25, 0.5 and 1 tried, MODEL_CARD.md)
  val_objects: 0.3
  split_seed: 0
tracker:
  calibration:
    enabled: false           # chosen again for these weights (docs/real-lidar.md): off gains
                             # on the simulator's worlds and the real held-out cars together
  refinement:                # the jump check (design §3.7): a refined box more than 0.5 m
    jump_m: 0.5              # from the constant-velocity prediction gives way to the
    jump_ratio: 1.05         # prediction, refined, where 1.05 times as many first-scan points
                             # fit (chosen on the same worlds and the passed real cars,
                             # docs/real-lidar.md)
  registration:              # a frame registration cannot register (too few points) keeps
    lost_motion: world       # the last box still in the world, carried by the scans' poses,
    lost_still_speed: 0.2    # moved on by the car's own motion in the world over its last 10
                             # boxes where that is >= 0.2 m a frame (design §3.6; carry, still,
                             # still_sparse and world tried on the six worlds and the far
                             # world, seeds 0 and 1: docs/real-lidar.md)
  hold:                      # objects still in the world held where they stand (design
    enabled: true            # §3.11), from the scans' poses (data.poses: the tree's poses
    window: 50               # file, else KISS-ICP): chosen on the same six worlds with
                             # KISS-ICP's poses, seeds 0 and 1; the last 50 boxes (10, 20,
                             # 30 and 50 tried; docs/real-lidar.md)
    centre: first            # a still car stands at its first (given) box, carried by the
    still_m: 0.6             # poses, and is turned as it; still within 0.6 m of it, put
    hold_m: 0.05             # back beyond 0.05 m and 0.05 rad: chosen on the six worlds
    yaw_rad: 0.05            # and the far world, seeds 0 and 1 (window 100, still_m 0.4 /
                             # 0.8, hold_m 0 / 0.2, yaw_rad 0 / 0.1 / 0.2 tried)
train:
  init_weights: runs/synthetic_car_normalised/best.pt   # stage 2b
  out_dir: runs/synthetic_car_mined
  epochs: 3
  lr: 1.0e-4
  lr_step_epochs: 2
  lr_decay: 0.3
  max_steps_per_epoch: 40    # 1280 samples an epoch
  validate_start: true
