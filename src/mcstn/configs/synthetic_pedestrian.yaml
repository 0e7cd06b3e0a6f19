# MCSTN, class Pedestrian: the config of the shipped `synthetic-pedestrian` weights (stage 2
# of synthetic_stage2.yaml, from stage 1 synthetic_pedestrian_base.yaml) and their test-time
# stages. See MODEL_CARD.md.
#   mcstn train --config configs/synthetic_pedestrian.yaml
_base_: synthetic_stage2.yaml
data:
  category: Pedestrian
train:
  init_weights: runs/synthetic_pedestrian_base/best.pt
  out_dir: runs/synthetic_pedestrian
tracker:
  # The test-time stages of the shipped weights, in the order they run (design §3.2); the one
  # source of their defaults (see synthetic_car.yaml). Chosen on the simulator's validation
  # worlds (docs/real-lidar.md).
  dense_points: 10          # first-box points from which refinement runs
  lost:
    min_score: 0.45         # a network score below this is lost (design §3.4)
  registration_alone:
    enabled: false
  empty_search:             # an empty search region keeps the last box
    enabled: true
    fallback: keep
  adaptation:
    enabled: false          # opt-in (design §3.5)
  hold:                     # objects still in the world, from the scans' poses (design
    enabled: false          # §3.11): not measured for pedestrians
  calibration:
    enabled: false          # it lowers pedestrians' Success on the validation worlds
  refinement:               # by the first scan's points (design §3.7): hips and up only
    enabled: true           # (points higher than 0.6 m above the box bottom; legs move)
    clearance_m: 0.6
  registration:             # beside the network (design §3.6): its box below score 0.4
    enabled: true           # (0.2-0.6 tried on the streets, rows and far worlds, seeds 0 and
    below_score: 0.4        # 1: docs/real-lidar.md); no every-frame comparison
    compare_sparse: false
    lost_motion: world      # a lost step: still in the world, moved on by the person's own
    lost_still_speed: 0.1   # motion there from 0.1 m a frame (carry and 0.02-0.2 tried on the
                            # streets, rows and far worlds, seeds 0 and 1: docs/real-lidar.md)
  height_prior:             # at most 0.0025 m a frame + 2 % of the ground distance moved
    enabled: true
    step_m: 0.0025
    grade: 0.02
