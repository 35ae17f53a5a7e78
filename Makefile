# rbcsed: two commands on a fresh machine.
#   make run   - set up (venv, pinned packages, LAMMPS plugin) and run the default (demo) pipeline
#   make test  - set up and run the test suite
# Both are idempotent: set-up steps are skipped when their outputs are newer than their inputs.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.rbcsed-installed
CORES ?= all

PLUGIN_SRC := $(wildcard src/rbcsed/plugin/*.cpp)
PLUGIN_HDR := $(wildcard src/rbcsed/plugin/*.h)
PLUGIN := build/rbcsedplugin.so

.PHONY: setup plugin run test test-slow lint bench clean

setup: $(STAMP) plugin

# venv + pinned packages (requirements.lock pins every transitive package; pyproject.toml pins the direct ones)
$(STAMP): pyproject.toml requirements.lock
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -c requirements.lock -e '.[test]'
	touch $(STAMP)

# The C++ LAMMPS plugin (WLC-POW bonds, per-cell area/volume constraints), compiled against the pip LAMMPS wheel
# with the venv's MPICH compiler wrapper. See src/rbcsed/plugin/README.md.
plugin: $(if $(PLUGIN_SRC),$(PLUGIN))

$(PLUGIN): $(PLUGIN_SRC) $(PLUGIN_HDR) $(STAMP)
	@mkdir -p build
	LMP_DIR=$$($(PY) -c 'from rbcsed.lammps.env import lammps_package_dir as d; print(d())'); \
	$(VENV)/bin/mpicxx -std=c++17 -O3 -fPIC -shared -Wall -I$$LMP_DIR/include/lammps -Isrc/rbcsed/plugin \
	  $(PLUGIN_SRC) -o $@.tmp -L$$LMP_DIR -l:liblammps.so.0 -Wl,-rpath,$$LMP_DIR && mv $@.tmp $@

# The demo preset (config/config.yaml) with the local profile, then the HTML report (docs/workflow.md)
run: setup
	$(VENV)/bin/snakemake --cores $(CORES) --workflow-profile workflow/profiles/default
	$(VENV)/bin/snakemake --workflow-profile workflow/profiles/default --report results/report/report.html
	@# the demo's tables against the stored ones (tests/data/demo_tables): a report, not a gate (a changed config
	@# changes them on purpose)
	-@$(VENV)/bin/rbcsed report compare-tables results/report/tables

test: setup
	$(VENV)/bin/pytest -q

# ruff on the Python code and snakemake --lint / snakefmt on the workflow (also run as tests by `make test`)
lint: setup
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/snakefmt --check Snakefile workflow/
	$(VENV)/bin/snakemake --lint

test-slow: setup
	$(VENV)/bin/pytest -q -m slow

# The cluster path on a real single-node SLURM with job accounting (root only; docs/cluster.md): start the test
# cluster, run the SLURM tests, always stop the cluster again (also when a test fails or make is interrupted).
.PHONY: test-slurm
test-slurm: setup
	@trap 'bash tests/slurm/stop_cluster.sh' EXIT; \
	bash tests/slurm/start_cluster.sh && \
	RBCSED_SLURM_REQUIRED=1 $(VENV)/bin/pytest -q -m slurm tests/slurm

bench: setup
	@for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf build
