# Stage 3b, measured and NOT shipped (the validation worlds' vans lose, MODEL_CARD.md): the
# shipped `synthetic-car` (stage 3, synthetic_car_mined.yaml) fine-tuned
# on labels that start at the road, as KITTI's do (design §4.11: the simulator's road 0-4 cm
# below the boxes, the miner's boxes from the ground up), with size normalisation along the
# ground only (model.scale_height: false, design §1.1: the heights stay the scan's metres).
# Validated each epoch (the starting weights as epoch 0) on the regenerated replayed scenes
# 17-18 and the held-out mined cars together, then measured against stage 3 on the eight
# validation worlds and their vans (docs/real-lidar.md). The test-time defaults are stage 3's.
#   mcstn synth --out data/realistic_train_road --trajectories KITTI/label_02 --scenes 19 \
#       --frames 200 --seed 2 --sensor random
#   mcstn synth --out data/realistic_train_road --scenes 12 --first-scene 100 --frames 150 \
#       --seed 2 --sensor random --label-view all
#   mcstn mine --scans KITTI_ODOMETRY_00/scans --poses KITTI_ODOMETRY_00/poses.txt \
#       --out data/mined_kitti00_road --scan-files link
#   mcstn train --config configs/synthetic_car_road.yaml
# The measured run started from the shipped stage-3 file (train.init_weights=synthetic-car);
# --set model.reference_height=1.52 gives the run that normalises every box's height instead.
_base_: synthetic_car_mined.yaml
model:
  scale_height: false        # design §1.1
data:
  root: data/realistic_train_road
real_pairs:
  root: data/mined_kitti00_road
train:
  init_weights: runs/synthetic_car_mined/best.pt   # stage 3
  out_dir: runs/synthetic_car_road
  epochs: 4
