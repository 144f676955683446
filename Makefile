# make run  — create .venv if missing, install fsil, fly the flagship scenario (debris3d)
# make test — create .venv if missing, install fsil with its test tools, run every test
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: run test corridor bench golden campaign clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/fsil run scenarios/debris3d.toml --json runs/debris3d/summary.json --plot runs/debris3d/trajectories.png

corridor: $(STAMP)
	$(VENV)/bin/fsil run scenarios/corridor2d.toml --json runs/corridor2d/summary.json --plot runs/corridor2d/trajectories.png

# Two workers, one test file each at a time (a file's tests share its fixed ports); then the
# wall-clock tests alone, so that no other test's load stalls their real-time loops.
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile -m "not realtime and not campaign"
	$(PY) -m pytest -q -m realtime

clean:
	rm -rf runs .pytest_cache

bench: $(STAMP)
	$(PY) tools/bench.py

# The whole fault matrices (every fault kind on one vehicle of the debris3d swarm): minutes, so not in make test,
# which flies their smoke tier
campaign: $(STAMP)
	$(PY) -m pytest -q hil_tests/test_swarm_faults.py

# Regenerate the golden summaries under tests/golden/ (a change that moves a figure does this in its commit)
golden: $(STAMP)
	$(PY) tests/golden/golden.py
