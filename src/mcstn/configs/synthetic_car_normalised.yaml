# Stage 2b of the shipped `synthetic-car` weights: stage 2 (synthetic_car.yaml) continued for
# 2 epochs on the same simulated world with size normalisation (design §1.1), so that stage 3
# (synthetic_car_mined.yaml) starts from weights that already see every car 3.9 m long.
# Selected on the simulator's validation scenes, as stage 2. See MODEL_CARD.md.
#   mcstn train --config configs/synthetic_car_normalised.yaml
_base_: synthetic_car.yaml
model:
  reference_length: 3.9      # metres (design §1.1)
train:
  init_weights: runs/synthetic_car/best.pt   # stage 2
  out_dir: runs/synthetic_car_normalised
  epochs: 2
  lr: 1.0e-4
  validate_start: true
