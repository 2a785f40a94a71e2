# sh-gym: two entry points, `make demo` and `make test`. Both create .venv if
# missing, install the project into it, and are fast when already installed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# torch first, pinned: this machine holds a CPU build of 2.13.0 on disk; an
# unpinned torch (pulled by stable-baselines3) would fetch a multi-GB CUDA build.
TORCH := torch==2.13.0
EXTRAS := rl,test,notebooks,ray,sfc,docs

.PHONY: demo demo-env test install lint bench clean docs wheel-smoke results

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(TORCH)
	$(PY) -m pip install -q -e ".[$(EXTRAS)]"
	touch $(STAMP)

install: $(STAMP)

lint: install
	$(PY) -m ruff check sh_gym planners evaluation tests benchmarks

test: install lint docs wheel-smoke
	$(PY) -m pytest -q -m "not slow"

# The guide and API site (mkdocs-material + mkdocstrings), strict: a broken link, a missing
# page or an unresolvable API reference fails the build. Output in site/.
docs: install
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict -q

# Build the wheel, install it in a fresh venv outside the tree and run it (.ci/wheel_smoke.sh).
wheel-smoke: install
	bash .ci/wheel_smoke.sh $(PY)

demo: install
	$(PY) -m evaluation.demo_sh_mpc --out results
	$(PY) -m evaluation.demo --out results/bench --seeds 0-1

demo-env: install
	$(PY) -m evaluation.demo_env --out results

# The README's headline table: one sweep at one commit (docs/results/), then the table
# between the README's results markers. From scratch unless RESUME=1 (a resumed sweep
# must be of the same commit). About 20 min per 10 seeds on 2 idle cores.
RESULTS_SEEDS ?= 0-49
RESULTS_PLANNERS ?= sh-mpc,sfc-mpc,ellipsoid-mpc,ppo,sac
RESULTS_SCENARIOS ?= NarrowGap,Window,Forest,Clutter
RESULTS_CMD = sh-gym bench --planners $(RESULTS_PLANNERS) --scenarios $(RESULTS_SCENARIOS) --seeds $(RESULTS_SEEDS) --workers 2 --out docs/results
results: install
	$(if $(RESUME),,rm -rf docs/results)
	$(PY) -m evaluation $(subst sh-gym ,,$(RESULTS_CMD)) --no-progress
	$(PY) -m evaluation.results_table docs/results README.md --record "make results RESULTS_SEEDS=$(RESULTS_SEEDS)"

# Speed benchmarks (median and p95; minutes, not seconds). Others in benchmarks/:
# ellipsoid_baselines.py (acceptance + latency), sh_certificate.py, rl_throughput.py, soak.py.
bench: install
	$(PY) benchmarks/env_speed.py
	$(PY) benchmarks/lidar_speed.py
	$(PY) benchmarks/sh_fit.py
	$(PY) benchmarks/plan_latency.py --scenarios NarrowGap Clutter --seeds 10 --solvers sqp-qpoases

clean:
	rm -rf $(VENV) results .pytest_cache site
