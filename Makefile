# The two commands a newcomer needs: `make demo` and `make test`.
# Each sets up its own virtual environment in .venv on first use.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LIBRARY := libraries/plane2d.h5
FUNNELKIT := $(BIN)/python -m funnelkit

.PHONY: demo test library bench verify figures lint clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job on the built-in defaults: the default library (built if it is
# not there yet), its summary, its picture, then a flight through seed42.
demo: $(STAMP)
	test -f $(LIBRARY) || $(FUNNELKIT) build configs/plane2d.yaml -o $(LIBRARY) --jobs 2
	$(FUNNELKIT) inspect $(LIBRARY)
	mkdir -p runs
	$(FUNNELKIT) plot $(LIBRARY) -o runs/plane2d_library.png
	$(FUNNELKIT) fly --library $(LIBRARY) --forest seed42 --out runs/demo

test: $(STAMP)
	$(BIN)/python -m pytest

# Rebuild the shipped library from its config.
library: $(STAMP)
	$(FUNNELKIT) build configs/plane2d.yaml -o $(LIBRARY) --jobs 2

verify: $(STAMP)
	$(FUNNELKIT) verify $(LIBRARY) --samples 1000

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_build.py
	$(BIN)/python benchmarks/bench_online.py
	$(BIN)/python benchmarks/bench_evaluate.py
	$(BIN)/python benchmarks/bench_capacity.py
	$(BIN)/python benchmarks/bench_shift.py
	$(BIN)/python benchmarks/bench_tightness.py
	$(BIN)/python benchmarks/bench_forest_size.py
	$(BIN)/python benchmarks/bench_quad2d.py
	$(BIN)/python benchmarks/bench_quad3d_remainder.py
	$(BIN)/python benchmarks/bench_world3d.py
	$(BIN)/python benchmarks/bench_replan3d.py
	$(BIN)/python benchmarks/bench_quad3d.py --build configs/quad3d.yaml

# The paper's Figures 3, 4 and 5 into docs/figures/, and the 3-D figures: the
# quad3d library, a flight through a seeded 3-D forest and its animation (GIF).
LIBRARY3D := libraries/quad3d.h5
figures: $(STAMP)
	$(FUNNELKIT) figures --library $(LIBRARY) --library3d $(LIBRARY3D) -o docs/figures

lint: $(STAMP)
	$(BIN)/ruff check funnelkit tests benchmarks

clean:
	rm -rf $(VENV) runs .pytest_cache
