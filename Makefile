# The two commands a new user needs: `make demo` (set up + main job) and `make test` (set up + tests).
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo plan-study test venv clean bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

## Main job: a small density study on the bundled ramp network (closed-loop SUMO runs), then its report.
## Rerunning it skips the runs already finished.
demo: $(STAMP)
	$(BIN)/cosim sweep experiments/quick.toml --out results/quick
	$(BIN)/cosim report results/quick
	@echo "open results/quick/report/report.html"

## The planner-only study on the paper's cases (figures and plan.json under results/plan).
plan-study: $(STAMP)
	$(BIN)/cosim plan lane-change-jerk --out results/plan/lane-change-jerk
	$(BIN)/cosim plan consecutive --out results/plan/consecutive
	$(BIN)/cosim plan overtaking --out results/plan/overtaking
	$(BIN)/cosim plan half-lane --out results/plan/half-lane

## Whole test suite (unit + SUMO closed-loop; Xvfb and Chromium are installed for the GUI and browser tests
## where root and apt-get allow it, scripts/system-deps.sh). pytest's exit 5 ("no tests collected") is passed on
## unchanged, so an empty collection fails CI instead of passing it by accident.
test: $(STAMP)
	@scripts/system-deps.sh
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/plan_speed.py
	$(BIN)/python benchmarks/measures_speed.py
	$(BIN)/python benchmarks/cosim_speed.py
	$(BIN)/python benchmarks/measures_cost.py
	$(BIN)/python benchmarks/sweep_scaling.py
	$(BIN)/python benchmarks/long_run_memory.py
	$(BIN)/python benchmarks/cli_startup.py

clean:
	rm -rf $(VENV) results .pytest_cache
