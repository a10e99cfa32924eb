# The two commands of the README:  `make demo` (main job on the embedded default) and `make test`.
# Each creates or refreshes the virtual environment it needs (.venv, rebuilt when pyproject.toml changes).
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
export DVC_NO_ANALYTICS := 1
export PREFECT_SERVER_ANALYTICS_ENABLED := false
export PREFECT_HOME ?= $(CURDIR)/.prefect
# dvc.yaml's stage commands call `motiontrans` from the project's environment.
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: venv demo test test-fast docs lint clean-venv

venv: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# torch first, pinned: the CPU build that lies on disk (an unpinned torch pulls a CUDA build)
	$(BIN)/python -m pip install -q torch==2.13.0
	# every other dependency at the exact version the committed dvc.lock was built with
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[dev,docs]'
	# openpi's client, a test dependency (tests/deploy/test_openpi_client.py), without its declared
	# dependencies: 0.1.2 pins numpy<2. What its websocket client imports (msgpack, numpy, websockets,
	# typing_extensions) is installed above; dm-tree and pillow serve only its other modules.
	$(BIN)/python -m pip install -q --no-deps -c constraints.txt openpi-client
	@touch $(STAMP)

# The main job on the embedded default: generate the simulated sessions (DVC stage `synth`, cached),
# refresh the session index, then rebuild everything downstream (`dvc repro`) and the LeRobot
# export (exports/dvc.yaml, seconds), so that `dvc status` afterwards lists only the experiments.
demo: $(STAMP)
	$(BIN)/dvc repro synth
	$(BIN)/motiontrans index data/raw --out sessions.yaml
	$(BIN)/dvc repro dvc.yaml exports/dvc.yaml
	@echo "dataset: data/dataset   report: data/report/report.md   training view: data/training_view/metrics.json"
	@echo "policy: data/models/default   evaluation: data/evaluate/default (scripted: data/evaluate/scripted, replay: data/evaluate/replay, labels: data/evaluate/labels)"
	@cat data/evaluate/labels/table.md data/evaluate/default/table.md

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/python -m pytest -n 2 --dist loadscope

# The suite without the tests marked slow (pytest -m "not slow"): a quick check while working.
# CI runs `make test`, the whole suite.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadscope -m "not slow"

# The documentation site (mkdocs.yml, docs/) into site/; --strict: a broken link or anchor, or an
# API page mkdocstrings cannot render, fails the build. CI runs it after `make test`.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

clean-venv:
	rm -rf $(VENV)
