# omni-soccer: `make match` plays the main job, `make test` runs every check. Both set up first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
# Tests and matches discover only this machine (never set the deprecated ROS_LOCALHOST_ONLY).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: all setup test lint match bench bench-team bench-soak clean

all: test

setup:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "[setup] error: no $(PYTHON) on PATH; install Python 3.10-3.13 (apt-get install python3 python3-venv python3-dev)"; exit 2; }
	@$(PYTHON) tools/bootstrap.py

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

test: lint
	$(PY) -m pytest -n 2 --dist loadfile -q

match: setup
	$(PY) -m omni_bringup.match $(ARGS)

bench: setup
	@set -e; for b in bench/bench_*.py bench/lockstep_chain.py; do \
		case $$b in bench/bench_team.py|bench/bench_soak.py) continue;; esac; \
		echo "== $$b"; $(PY) $$b; done

# 11 full 4v4 games (an hour or more on 2 cores): full team vs baseline, one head vs three.
bench-team: setup
	$(PY) bench/bench_team.py $(ARGS)

# a 30-minute 4v4 lockstep match, memory and CPU sampled per process (ARGS="--minutes 5")
bench-soak: setup
	$(PY) bench/bench_soak.py $(ARGS)

clean:
	rm -rf $(VENV) build
