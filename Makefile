# Two commands: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEVSTAMP := $(VENV)/.installed-dev

.PHONY: demo test lint format bench clean setup weights

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e .
	touch $(STAMP)

$(DEVSTAMP): $(STAMP)
	$(PY) -m pip install -q -e ".[dev]"
	touch $(DEVSTAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/mcstn demo --out demo_out

test: $(DEVSTAMP)
	$(PY) -m pytest -n 2 tests

lint: $(DEVSTAMP)
	$(VENV)/bin/ruff check src tests benchmarks scripts
	$(VENV)/bin/ruff format --check src tests benchmarks scripts

format: $(DEVSTAMP)
	$(VENV)/bin/ruff format src tests benchmarks scripts
	$(VENV)/bin/ruff check --fix src tests benchmarks scripts

# Re-train the shipped weights (MODEL_CARD.md), Car and Pedestrian side by side on 2 cores
# (one thread each). Stage 1: the classic synthetic world. Stage 2: fine-tuning on the
# realistic world (real KITTI trajectories of scenes 0-18 replayed with simulated points, plus
# generated streets labelled all around, a random LiDAR per scene). Then copy best.pt into
# the package. KITTI_LABELS: a KITTI tracking label_02 folder (labels and calib only).
# Stage 3 (Car): the parked cars mined from KITTI odometry 00 (real scans, poses; no labels)
# mixed into stage 2's world (configs/synthetic_car_mined.yaml), from stage 2b (stage 2 continued
# with size normalisation, configs/synthetic_car_normalised.yaml). KITTI_ODOMETRY: that sequence.
# These stages were trained on labels 2-10 cm above the road (mined: 5 cm), the simulator's and
# the miner's defaults then: ROAD_BELOW and BOTTOM_GAP keep them (design §4.11).
ROAD_BELOW := --road-below 0.02,0.1
BOTTOM_GAP := --bottom-gap 0.05
KITTI_LABELS ?= ../shared/data/kitti_tracking/label_02
KITTI_ODOMETRY ?= ../shared/data/kitti_odometry_00
MCSTN := $(VENV)/bin/mcstn

weights: $(STAMP)
	test -d $(KITTI_LABELS) || (echo "KITTI_LABELS=$(KITTI_LABELS) is not a label_02 folder" && false)
	test -f $(KITTI_ODOMETRY)/poses.txt || (echo "KITTI_ODOMETRY=$(KITTI_ODOMETRY) has no poses.txt" && false)
	$(MCSTN) synth --out data/synthetic_train --scenes 16 --frames 150 --seed 1 $(ROAD_BELOW) --quiet
	$(MCSTN) train --config configs/synthetic_car_base.yaml & \
	$(MCSTN) train --config configs/synthetic_pedestrian_base.yaml & \
	wait
	$(MCSTN) synth --out data/realistic_train --trajectories $(KITTI_LABELS) --scenes 19 \
		--frames 200 --seed 2 --sensor random $(ROAD_BELOW) --quiet & \
	$(MCSTN) synth --out data/realistic_train --scenes 12 --first-scene 100 --frames 150 \
		--seed 2 --sensor random --label-view all $(ROAD_BELOW) --quiet & \
	wait
	$(MCSTN) train --config configs/synthetic_car.yaml & \
	$(MCSTN) train --config configs/synthetic_pedestrian.yaml & \
	wait
	$(MCSTN) mine --scans $(KITTI_ODOMETRY)/scans --poses $(KITTI_ODOMETRY)/poses.txt \
		--out data/mined_kitti00 --scan-files link $(BOTTOM_GAP) --quiet
	$(MCSTN) train --config configs/synthetic_car_normalised.yaml
	$(MCSTN) train --config configs/synthetic_car_mined.yaml
	$(PY) scripts/ship_weights.py runs/synthetic_car_mined/best.pt synthetic-car --config synthetic_car_mined \
		--set model.scale_height=false --set model.max_height=1.8
	$(PY) scripts/ship_weights.py runs/synthetic_pedestrian/best.pt synthetic-pedestrian --config synthetic_pedestrian

bench: $(STAMP)
	$(PY) benchmarks/run.py $(BENCH_ARGS)

clean:
	rm -rf $(VENV) demo_out build dist src/*.egg-info
