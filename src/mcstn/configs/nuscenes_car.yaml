# nuScenes, class car (design §6). The paper evaluates the KITTI-trained model on the 150 val
# scenes (data.class_mapping picks it); training on train_track uses lr x 0.2 every 2 epochs.
# The nuScenes reader is a later issue: this file only fixes the numbers.
_base_: kitti_car.yaml
data:
  dataset: nuscenes
  root: data/nuscenes       # placeholder: nuScenes root (v1.0-trainval)
  category: car
  train_split: train_track
  val_split: val
  test_split: val
  key_frames_only: false
train:
  lr_step_epochs: 2
  out_dir: runs/nuscenes_car
