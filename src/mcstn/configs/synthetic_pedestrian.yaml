# MCSTN, class Pedestrian: the config of the shipped `synthetic-pedestrian` weights (stage 2,
# see synthetic_car.yaml and MODEL_CARD.md).
#   mcstn train --config configs/synthetic_pedestrian.yaml
_base_: synthetic_car.yaml
data:
  category: Pedestrian
train:
  init_weights: runs/synthetic_pedestrian_base/best.pt
  out_dir: runs/synthetic_pedestrian
tracker:
  # the score below which a frame is lost (docs/real-lidar.md), chosen on the simulator's
  # validation world; first-frame calibration stays off for pedestrians (it lowers their
  # Success there and on PandaSet; the car config this file builds on turns it on)
  calibration: false
  lost_score: 0.45
  # registration beside the network (design §3.6): a frame scoring below 0.3 takes
  # registration's box, chosen on the simulator's validation world; no every-frame comparison
  registration_below_score: 0.3
  registration_compare_points: 0
  # refinement by the first scan's points (design §3.7): pedestrians whose first box holds
  # >= 10 points, their points higher than 0.6 m above the box bottom only (the legs move);
  # chosen on the simulator's validation worlds (docs/real-lidar.md)
  refinement_min_points: 10
  refinement_clearance_m: 0.6
  # an empty search region (fewer than min_points points) keeps the last box instead of
  # trusting the network there; chosen on the simulator's validation worlds
  on_no_points: keep
  # the height prior (design §3.9): at most 0.0025 m a frame plus 2 % of the ground distance
  # moved (a pedestrian's height is the network's least certain output); chosen on the
  # simulator's validation worlds
  climb_step_m: 0.0025
  climb_grade: 0.02
