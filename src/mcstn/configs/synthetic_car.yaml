# MCSTN, class Car: the config of the shipped `synthetic-car` weights (stage 2 of
# synthetic_stage2.yaml, from stage 1 synthetic_car_base.yaml) and their test-time stages.
# See MODEL_CARD.md.
#   mcstn train --config configs/synthetic_car.yaml
_base_: synthetic_stage2.yaml
data:
  category: Car
train:
  init_weights: runs/synthetic_car_base/best.pt
  out_dir: runs/synthetic_car
tracker:
  # The test-time stages of the shipped weights, in the order they run (design §3.2). This
  # block is the one source of the shipped defaults: `models.json` names this file, and
  # `mcstn track`, `Tracker.from_pretrained` and `mcstn eval --config` read it. Chosen on the
  # simulator's validation worlds (docs/real-lidar.md).
  dense_points: 20          # first-box points: refinement from 20, registration's
                            # every-frame comparison below 20
  lost:
    min_score: 0.59         # a network score below this is lost (design §3.4)
  registration_alone:
    enabled: false
  empty_search:
    enabled: false          # an empty search region keeps the network's box
  adaptation:
    enabled: false          # opt-in (design §3.5)
  hold:                     # objects still in the world, from the scans' poses (design
    enabled: false          # §3.11): on in the shipped stage 3 (synthetic_car_mined.yaml)
  calibration:              # first-frame calibration of cars with >= 40 first-box points
    enabled: true
    min_points: 40
  refinement:               # by the first scan's points, dense cars (design §3.7)
    enabled: true
  registration:             # beside the network (design §3.6): its box below score 0.4,
    enabled: true           # and sparse cars compare the two every frame
    below_score: 0.4
    compare_sparse: true
  height_prior:             # at most 0.01 m a frame + 3 % of the ground distance moved
    enabled: true
    step_m: 0.01
    grade: 0.03
