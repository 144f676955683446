# make run  — create .venv if missing, install fsil, fly the flagship scenario (debris3d)
# make test — create .venv if missing, install fsil with its test tools, run every test
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
BENCH_STAMP := $(VENV)/.installed-bench-stamp

.PHONY: run test corridor bench bench-campaign golden campaign campaign-smoke clean rerun-screenshot

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/fsil run scenarios/debris3d.toml --json runs/debris3d/summary.json --plot runs/debris3d/trajectories.png

corridor: $(STAMP)
	$(VENV)/bin/fsil run scenarios/corridor2d.toml --json runs/corridor2d/summary.json --plot runs/corridor2d/trajectories.png

# Two stages. (1) The CPU-bound tests on two workers, one test file each at a time (a file's tests share its fixed
# ports and its module-scoped flights), and beside them the served tests (-m served: MAVSDK scripts and ground
# stations against `fsil serve`, paced at a few times real time, so mostly waiting on the wall clock), four files
# at a time, each on ports of its own; their output follows the CPU-bound tests' (SERVED_LOG). (2) The wall-clock
# tests, alone, so that no other test's load stalls their real-time loops; they are mostly waiting too (two
# real-time flights of a minute each, under half a core each), so two run at once: one test per work unit, handed
# out in collection order (hil_tests first), so the two flights start together, one on each worker.
SERVED_LOG := .pytest-served.log
test: $(STAMP)
	@$(PY) -m pytest -q -n 4 --dist loadfile -p no:cacheprovider -m "served and not campaign and not realtime" \
		> $(SERVED_LOG) 2>&1 & served=$$!; \
	$(PY) -m pytest -q -n 2 --dist loadfile -m "not realtime and not campaign and not served"; cpu=$$?; \
	wait $$served; srv=$$?; echo "-- the served tests, run beside them:"; cat $(SERVED_LOG); \
	test $$cpu -eq 0 && test $$srv -eq 0
	$(PY) -m pytest -q -n 2 --dist loadgroup -m realtime hil_tests tests

clean:
	rm -rf runs .pytest_cache

# The benchmark extra (RotorPy, the peer flown beside fsil) on top of the test install
$(BENCH_STAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,bench]'
	@touch $(BENCH_STAMP)

# fsil bench: every target's configuration, median of three rounds, its floor and RotorPy beside it, the memory
# flight, the campaign pool and the per-component breakdown (about 13 minutes); printed, and kept as JSON
bench: $(BENCH_STAMP)
	$(VENV)/bin/fsil bench --json runs/bench/bench.json

# The campaign tier (minutes, so not in make test, which flies a smoke tier of each): every test marked campaign
# (fifty nominal flights for false alarms, debris3d in the winds of more seeds and its whole flight over seven
# virtual buses and across seven processes against its golden summaries, twenty nominal flights of the 6-DOF quad,
# its sensor faults over seeds 2 and 3, the geofence's other GF_ACTIONs, the 6-DOF quad on the sticks); then fsil campaign's swarm campaign
# (vehicle 1 of debris3d broken by each fault class, the others must complete with no collision), CAN campaign
# (the bus faults over the virtual bus, three seeds), nominal campaign (200 flights, wind by seed: its false-alarm
# rate printed, every run must raise nothing) and the catalogue campaign (every supported unit x type on
# mission_single and mission_6dof, three seeds, each expecting what the catalogue derives from the recovery policy)
campaign: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile -m campaign hil_tests tests
	$(VENV)/bin/fsil campaign campaigns/swarm.toml --report runs/campaigns/swarm/report --junit runs/campaigns/swarm/junit.xml
	$(VENV)/bin/fsil campaign campaigns/can.toml --report runs/campaigns/can/report --junit runs/campaigns/can/junit.xml
	$(VENV)/bin/fsil campaign campaigns/nominal.toml --report runs/campaigns/nominal/report --junit runs/campaigns/nominal/junit.xml
	$(VENV)/bin/fsil campaign campaigns/catalog.toml --report runs/campaigns/catalog/report --junit runs/campaigns/catalog/junit.xml

# The smoke campaign (about a minute on two cores), its report, and the README's picture of its outcome matrix
campaign-smoke: $(STAMP)
	$(VENV)/bin/fsil campaign campaigns/smoke.toml --report runs/campaigns/smoke/report --junit runs/campaigns/smoke/junit.xml
	cp runs/campaigns/smoke/report/outcome-matrix.png docs/campaign-report.png

# fsil campaign's pool: 40 runs on 1 worker, then on 2, three pairs in turn (the median ratio printed, target <= 0.6)
bench-campaign: $(STAMP)
	$(PY) tools/bench_campaign.py

# Regenerate the golden summaries under tests/golden/ (a change that moves a figure does this in its commit)
golden: $(STAMP)
	$(PY) tests/golden/golden.py

# A screenshot of the default blueprint, rendered by rerun's web viewer in headless Chromium (software WebGL,
# everything on 127.0.0.1, no host names resolved): docs/rerun-blueprint.png. Needs
# Debian's chromium (installed here with apt-get if missing, as root). About 30 s on two cores.
rerun-screenshot: $(STAMP) chromium
	@mkdir -p runs/rerun
	@# exit status 1 is expected: with GPS lost the mission's checks fail (SAFE_MODE), which is the point
	$(VENV)/bin/fsil run scenarios/mission_single.toml --fault gps:off:0@26.5 --rerun runs/rerun/mission_single.rrd --quiet || test $$? -eq 1
	$(PY) tools/rerun_screenshot.py runs/rerun/mission_single.rrd docs/rerun-blueprint.png

.PHONY: chromium
chromium:
	@command -v chromium >/dev/null 2>&1 || { test "$$(id -u)" = 0 || { echo "needs Debian's chromium: sudo apt-get install chromium" >&2; exit 1; }; \
		apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; }
