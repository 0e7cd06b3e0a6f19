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

# Re-train the shipped weights (MODEL_CARD.md): synthetic world, Car and Pedestrian side by
# side on 2 cores (one thread each, about 70 min), then copy best.pt into the package.
weights: $(STAMP)
	$(VENV)/bin/mcstn synth --out data/synthetic_train --scenes 16 --frames 150 --seed 1 --quiet
	$(VENV)/bin/mcstn train --config configs/synthetic_car.yaml & \
	$(VENV)/bin/mcstn train --config configs/synthetic_pedestrian.yaml & \
	wait
	$(PY) scripts/ship_weights.py runs/synthetic_car/best.pt synthetic-car
	$(PY) scripts/ship_weights.py runs/synthetic_pedestrian/best.pt synthetic-pedestrian

bench: $(STAMP)
	$(PY) benchmarks/run.py

clean:
	rm -rf $(VENV) demo_out build dist src/*.egg-info
