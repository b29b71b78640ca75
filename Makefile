# hevdp — the two commands: `make run` and `make test`. Both set up .venv on a fresh machine.
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.stamp-install
HEVDP  := $(BIN)/hevdp
# Extra cycle folders (cycles/PROVENANCE.md); the shared data set's copies if present.
export HEVDP_CYCLE_PATH ?= $(shell [ -d ../shared/cycles ] && cd ../shared/cycles && pwd)

.PHONY: run test bench bench-dpm setup reproduce reproduce-quick models table-6.2 convergence periodic cost cost-tables sizing sizing-motors sizing-supercap thermal start-stop causal realtime architectures cycle-library clean help

help:
	@echo "make test       set up .venv and run the test suite"
	@echo "make bench      speed and memory benchmarks -> BENCHMARKS.md figures"
	@echo "make bench-dpm DPM=DIR  hevdp against DPM (its dpm.m in DIR) in GNU Octave, same problem"
	@echo "make models     component figures -> results/models/"
	@echo "make table-6.2  the four DP configurations of Table 6.2 -> results/tables/table_6_2.md (long)"
	@$(PYTHON) hevdp/config/studies.py
	@echo "make reproduce  every chapter-6 study (resumed) and the report beside the thesis -> results/report/ (long)"
	@echo "make reproduce-quick  the same on coarse grids (minutes) -> results/quick/report/"

# Each study target owns its results folder: --force replaces a folder of an older version of
# the scenario atomically (an unchanged scenario resumes; docs/reliability.md). $(TABLES): the
# study writes its tables into results/tables/ too, under the thesis tables' names, once every
# case has finished (output.tables_dir).
TABLES := --set output.tables_dir=results/tables

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,mat]'
	@touch $@

setup: $(STAMP)

run: $(STAMP)
	$(HEVDP) run configs/reference.yaml --force

# two pytest workers (pytest-xdist), a test file each at a time: a fresh clone's kernels compile
# two at a time (docs/dev/notes.md); TEST_WORKERS=0 runs the suite in one process. The package's
# bytecode first: where PYTHONDONTWRITEBYTECODE is set (CI images), each of the suite's child
# processes would compile hevdp's sources again (the child-process test files 9 % slower).
TEST_WORKERS ?= 2
test: $(STAMP)
	@$(BIN)/python -m compileall -q hevdp || true
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# every study of chapter 6 (hevdp/report/studies.yaml), resumed where done -> results/report/report.{md,html}
reproduce: $(STAMP)
	$(HEVDP) reproduce

reproduce-quick: $(STAMP)
	$(HEVDP) reproduce --quick

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

# DPM is not shipped (benchmarks/README.md): DPM= names the folder holding its dpm.m
bench-dpm: $(STAMP)
	$(BIN)/python benchmarks/dpm_compare.py $(if $(DPM),--dpm "$(DPM)")

models: $(STAMP)
	$(HEVDP) plot models

table-6.2: $(STAMP)
	$(HEVDP) table 6.2 configs/reference.yaml

# fuel over the SOC grid spacing 1e-2 ... 3e-5 (boundary-line convergence) -> results/tables/
convergence: $(STAMP)
	$(HEVDP) table convergence configs/reference.yaml

# series vs parallel vs fuel-cell hybrid bus on the three bus cycles at equal battery (docs/architectures.md)
architectures: $(STAMP)
	$(HEVDP) run configs/architectures.yaml --out results/architectures --force

# the three buses and the series bus's causal strategies on every bus cycle of cycles/index.yaml
cycle-library: $(STAMP)
	$(HEVDP) run configs/cycle_library.yaml --out results/cycle_library/architectures --force
	$(HEVDP) run configs/cycle_library_causal.yaml --out results/cycle_library/causal --force
	$(HEVDP) cycles library-table results/cycle_library

periodic: $(STAMP)
	$(HEVDP) run configs/periodic.yaml --force

# Tables 6.9-6.14 (+ Appendix C) and Figs. 6.20-6.23; an interrupted run resumes where it stopped
cost: $(STAMP)
	$(HEVDP) run configs/cost_optimal.yaml --out results/cost_optimal --force $(TABLES)

# minimum EGU power over battery capacity (thesis 6.2, Fig. 6.5/6.6, Pareto table)
sizing: $(STAMP)
	$(HEVDP) run configs/sizing_sources.yaml --out results/sizing_sources --force $(TABLES)

# minimum S2 / S1 torques of the traction motors (thesis 6.3.2, Table 6.5, Fig. 6.13)
sizing-motors: $(STAMP)
	$(HEVDP) run configs/sizing_motors.yaml --out results/sizing_motors --force $(TABLES)
	$(HEVDP) run configs/sizing_motors_gears.yaml --out results/sizing_motors_gears --force $(TABLES)

# motor sizes with the 51 F supercap (Table 6.7) and with the smallest supercap (Table 6.8)
sizing-supercap: $(STAMP)
	$(HEVDP) run configs/sizing_motors_supercap.yaml --out results/sizing_motors_supercap --force $(TABLES)
	$(HEVDP) run configs/sizing_motors_supercap_min.yaml --out results/sizing_motors_supercap_min --force $(TABLES)

# SOC x battery temperature, cooling power as a second control (Table 6.15, Fig. 6.27)
thermal: $(STAMP)
	$(HEVDP) run configs/thermal.yaml --out results/thermal --force $(TABLES)

# SOC x engine state of Table 6.16, minimum idle time swept (Figs. 6.29, 6.30, table)
start-stop: $(STAMP)
	$(HEVDP) run configs/start_stop.yaml --out results/start_stop --force $(TABLES)

# thermostat, power follower, ECMS, A-ECMS against the DP optimum (thesis ch. 3, docs/causal.md),
# on the series, fuel-cell and parallel buses
causal: $(STAMP)
	$(HEVDP) run configs/causal.yaml --out results/causal --force $(TABLES)
	$(HEVDP) run configs/causal_fuelcell.yaml --out results/causal_fuelcell --force $(TABLES)
	$(HEVDP) run configs/causal_parallel.yaml --out results/causal_parallel --force $(TABLES)

# SDP, shortest-path SDP, DP-horizon MPC, DP rules and A-ECMS, each trained on the other bus cycles and
# tested on the one left out, against its DP optimum (docs/realtime.md)
realtime: $(STAMP)
	$(HEVDP) run configs/realtime.yaml --out results/realtime --force $(TABLES)

# the tables of a finished cost run into results/tables/ again (resumed: no case is solved again)
cost-tables: $(STAMP)
	$(HEVDP) run configs/cost_optimal.yaml --out results/cost_optimal $(TABLES)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
