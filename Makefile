# Two commands set everything up on a fresh machine: `make train` and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

# `make train` trains the nominal Go2 (preset=nominal) until it meets the walking criteria
# (configs/conditions/nominal_commands.yaml) or its 15-minute cap binds, and says which
# (resumable). Recipe overrides go in ARGS and keep both stops, e.g. `make train
# ARGS="seed=1"`; another preset (`make train ARGS="preset=embodiment"`) brings its own stops
# (no walking-criteria stop there: only the 15-minute cap and its frame budget).
ARGS ?=

.PHONY: install train test lint bench clean gl-deps mutation mutation-smoke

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

test: $(STAMP) gl-deps
	$(BIN)/ruff check embodyrl recipes tests benchmarks tools experiments
	$(BIN)/ruff format --check embodyrl recipes tests benchmarks tools experiments
	$(BIN)/python -m pytest tests

lint: $(STAMP)
	$(BIN)/ruff check --fix embodyrl recipes tests benchmarks tools experiments
	$(BIN)/ruff format embodyrl recipes tests benchmarks tools experiments

# Headless rendering (tests/eval/test_video.py renders for real): EGL with Mesa's software
# driver, installed from Debian only where missing (needs root; CI runs as root).
GL_LIBS := libEGL.so.1 libEGL_mesa.so.0
GL_DEBS := libegl1 libegl-mesa0 libgl1-mesa-dri
gl-deps:
	@missing=$$(for l in $(GL_LIBS); do ldconfig -p | grep -q "$$l" || echo "$$l"; done); \
	if [ -n "$$missing" ] && [ "$$(id -u)" = 0 ]; then \
		echo "installing $(GL_DEBS) (missing: $$missing)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
			--no-install-recommends $(GL_DEBS); \
	elif [ -n "$$missing" ]; then \
		echo "note: $$missing missing and not root: rendering tests will skip" \
			"(sudo apt-get install $(GL_DEBS))"; \
	fi

# Mutation score per module (docs/testing.md); slow: not part of `make test`.
# `make mutation MODULES="metrics history"` runs some; mutation-smoke runs the quick ones.
MODULES ?=
mutation: $(STAMP)
	nice -n 19 $(BIN)/python tools/mutation.py $(MODULES)

mutation-smoke: $(STAMP)
	nice -n 19 $(BIN)/python tools/mutation.py --smoke

bench: $(STAMP)
	$(BIN)/python benchmarks/env_throughput.py
	$(BIN)/python benchmarks/ppo_throughput.py
	$(BIN)/python benchmarks/adapter_throughput.py

clean:
	rm -rf $(VENV) outputs runs .pytest_cache
