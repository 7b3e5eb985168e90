# Two commands set everything up on a fresh machine: `make train` and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# `make train` trains the nominal Go2 (preset=nominal) until it meets the walking criteria
# (configs/conditions/nominal_commands.yaml) or its 15-minute cap binds, and says which
# (resumable). Recipe overrides go in ARGS and keep both stops, e.g. `make train
# ARGS="seed=1"`; another preset: `make train ARGS="preset=embodiment"`.
ARGS ?=

.PHONY: install train test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch 2.13.0 is the CPU wheel; pinning it first keeps pip from pulling a CUDA build.
	$(BIN)/pip install -q "torch==2.13.0"
	$(BIN)/pip install -q -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

train: $(STAMP)
	$(BIN)/python recipes/ppo_urma.py preset=nominal $(ARGS)

test: $(STAMP)
	$(BIN)/ruff check embodyrl recipes tests benchmarks
	$(BIN)/ruff format --check embodyrl recipes tests benchmarks
	$(BIN)/python -m pytest tests

lint: $(STAMP)
	$(BIN)/ruff check --fix embodyrl recipes tests benchmarks
	$(BIN)/ruff format embodyrl recipes tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/env_throughput.py
	$(BIN)/python benchmarks/ppo_throughput.py
	$(BIN)/python benchmarks/adapter_throughput.py

clean:
	rm -rf $(VENV) outputs runs .pytest_cache
