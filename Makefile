# Two entry points, both starting from a fresh machine: `make book` and `make test`.
# Everything is installed into $(VENV) from requirements.txt and this repository.
VENV ?= .venv
BIN := $(VENV)/bin
PYTHON ?= python3
export PATH := $(abspath $(BIN)):$(PATH)
export MUJOCO_GL ?= egl

.PHONY: book test student replays-other-cpu clean

$(BIN)/.installed: requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $@

## Build the book, executing every notebook in full mode (what readers see).
book: $(BIN)/.installed
	$(BIN)/jupyter-book build . -W -n --keep-going

## The student edition: every chapter without its reference solutions, checks kept (moirl_lite.student).
student: $(BIN)/.installed
	$(BIN)/python -m moirl_lite.student book _build/student

## Every notebook executed as a test and the unit tests, in fast mode, spread over the cores (pytest-xdist):
## the notebooks, the slowest items, are handed out first, one at a time (tests/conftest.py), and the unit
## tests fill in around them; a file marked xdist_group stays on one worker (its module fixtures run once).
JOBS ?= auto
test: $(BIN)/.installed
	MOIRL_FAST=1 $(BIN)/python -m pytest -n $(JOBS) --dist loadgroup --nbmake book/ tests

## The replays of shipped MuJoCo networks (tests/test_mujoco_envs.py) twice more: rounding as another processor
## would (MKL_CBWR=COMPATIBLE, MKL's SSE2 branch) and with MKL's own dispatch (the statistical path). CI runs it.
REPLAY_TESTS := tests/test_mujoco_envs.py -k "replay or shipped"
replays-other-cpu: $(BIN)/.installed
	MKL_CBWR=COMPATIBLE MOIRL_FAST=1 $(BIN)/python -m pytest $(REPLAY_TESTS)
	MOIRL_NUMERICS=native MOIRL_FAST=1 $(BIN)/python -m pytest $(REPLAY_TESTS)

clean:
	rm -rf _build $(VENV)
