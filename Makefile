# Admissibility Atlas. `make help` lists the targets.
#
# Cubes are file targets: each depends on its input cube(s), the configuration's content and
# the code of its stage, so a rerun with nothing changed does nothing and editing a criterion
# module rebuilds only the cubes downstream of it. Phony aggregates (atlas, atlas-quick, ...)
# only name file targets; no name is both.
#
#   make atlas                       default configuration -> outputs/*.nc
#   make atlas CONFIG=my.toml        keys of my.toml override the default -> outputs/my/*.nc
#                                    (a custom configuration never overwrites the default
#                                    atlas; OUT=dir chooses the directory)
#   make atlas RUNFLAGS='--workers 2'  (default --processes 2; or --scheduler ADDR, --serial,
#                                      --threads N)
#   make atlas-quick                 small grid -> outputs/quick/*.nc
SHELL := /bin/bash
.DELETE_ON_ERROR:
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MPLBACKEND := Agg
export OMP_NUM_THREADS ?= 1

DEFAULT_CONFIG := atlas/configs/default.toml
QUICK_CONFIG := atlas/configs/quick.toml
CONFIG ?= $(DEFAULT_CONFIG)
# outputs/ for the default configuration, outputs/NAME/ for CONFIG=.../NAME.toml, unless OUT is
# given (on the command line or in the environment)
ifeq ($(origin OUT),undefined)
ifeq ($(abspath $(CONFIG)),$(abspath $(DEFAULT_CONFIG)))
OUT := outputs
else
OUT := outputs/$(basename $(notdir $(CONFIG)))
endif
endif
# A CONFIG that does not exist generates no criteria list: the goals then stop at the one-line
# "make: CONFIG=... does not exist" of $(CFG_STAMP), and `make -n` still shows the commands.
CONFIG_FOUND := $(wildcard $(CONFIG))
# 2 processes: the stages' many small NumPy calls hold the GIL, so threads gain little
RUNFLAGS ?= --processes 2
ATLAS := $(BIN)/atlas
# Order-only prerequisite of every stage: the installed venv. The tests, already running inside
# it, pass VENV_DEP= so that a nested make never reinstalls it.
VENV_DEP ?= $(STAMP)

.PHONY: help venv test check lint docs bench clean atlas atlas-quick cubes figures verify verify-quick \
	regimes regimes-resume regimes-quick stability stability-resume stability-quick \
	stability-double-chain

help:  ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | sort

# One set-up of the venv at a time: two makes in a fresh clone (`make atlas` twice) would run
# two pips into one .venv (one died inside pip with an AssertionError). The second waits on the
# lock (flock(1), util-linux; where it is missing the set-up runs unlocked), then finds the
# stamp newer than pyproject.toml and stops. The last step compiles the stages' numba kernels
# (cached in the modules' __pycache__) now, not in each worker of the first `make atlas`.
# The venv's own pip (that of `python -m venv`) installs pyproject projects editable, so it is
# not upgraded first. --no-compile: pip would byte-compile every file of every dependency
# (~9500 files, ~25 CPU s, serially), most of which no run imports; Python writes the .pyc of a
# module at its first import instead. The kernels compile in two processes at once, half each
# (~15 CPU s in one process; 9 s for the larger half).
VENV_LOCK := $(VENV).lock
# `$(call LOCKED,FILE,WHAT)`: shell prefix that takes an exclusive lock on FILE on descriptor 9
# for the rest of the recipe line, saying once that it waits for WHAT
LOCKED = if command -v flock > /dev/null; then exec 9> $(1); \
	flock -n 9 || { echo "make: waiting for $(2) (lock $(1))" >&2; flock 9; }; fi
$(STAMP): pyproject.toml
	@$(call LOCKED,$(VENV_LOCK),another make that is setting up $(VENV)); \
	if [ -f $@ ] && [ $@ -nt pyproject.toml ]; then echo "make: $(VENV) was set up meanwhile"; exit 0; fi; \
	set -ex; \
	$(PY) -m venv $(VENV); \
	$(BIN)/pip install -q --no-compile -e '.[test,docs]'; \
	$(BIN)/python -m atlas.pipeline.compiled --part 1/2 > /dev/null & \
	$(BIN)/python -m atlas.pipeline.compiled --part 2/2 > /dev/null; \
	wait $$!; \
	touch $@

venv: $(STAMP)  ## create .venv and install the package with the test and docs extras

# two pytest workers (pytest-xdist): CI and this machine have 2 cores. loadgroup: the groups of
# tests/conftest.py (a module's shared set-up, the compiled simulator engine) run whole on one
# worker, once; every other test goes to whichever worker is free
TESTFLAGS ?= -n 2 --dist loadgroup
test: $(STAMP)  ## run the test suite (TESTFLAGS='-n 0' runs it in one process)
	MPLCONFIGDIR=$$(mktemp -d) $(BIN)/python -m pytest -q --mpl $(TESTFLAGS)

lint: $(STAMP)  ## ruff lint and format check, and the import contracts (docs/architecture.md)
	$(BIN)/ruff check atlas benchmarks pipelines tests docs/hooks.py
	$(BIN)/ruff format --check atlas benchmarks pipelines tests docs/hooks.py
	$(BIN)/lint-imports

check: lint test  ## lint + tests

# the documentation site (mkdocs.yml; generated pages from docs/hooks.py): --strict fails on a
# broken link, a page missing from the navigation or an unresolved API reference
docs: $(STAMP)  ## build the documentation site into site/ (mkdocs build --strict; offline)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

clean:  ## remove generated outputs (keeps outputs/README.md)
	find outputs -mindepth 1 ! -name README.md -exec rm -rf {} +

# --- configuration --------------------------------------------------------------------------
# The cubes depend on the configuration's *content*: $(CFG_STAMP) holds the default and the
# user file concatenated, and is rewritten (forcing a rebuild) only when that text changes, so
# switching CONFIG rebuilds everything and touching a file without editing it rebuilds nothing.
CFG_STAMP := $(OUT)/.config.stamp
CFG_TEXT_CMD := cat $(DEFAULT_CONFIG) $(CONFIG)
ifneq ($(shell $(CFG_TEXT_CMD) 2>/dev/null | cmp -s - $(CFG_STAMP) && echo same),same)
.PHONY: $(CFG_STAMP)
endif
$(CFG_STAMP):
	@test -f $(CONFIG) || { echo "make: CONFIG=$(CONFIG) does not exist" >&2; exit 2; }
	@mkdir -p $(@D)
	@$(CFG_TEXT_CMD) > $@.$$$$.tmp && mv $@.$$$$.tmp $@

# --- code each stage depends on -------------------------------------------------------------
# Shared cube infrastructure (core, cubes, pipeline, command line): any change rewrites every
# cube.
INFRA_SRC := atlas/__init__.py $(wildcard atlas/core/*.py atlas/cubes/*.py atlas/cli/*.py \
	atlas/pipeline/*.py) atlas/pipeline/stages/__init__.py
# Steady-state core: the lattices, the solver, the steady state and the links (every cube is
# downstream of the profiles built from them).
CORE_SRC := $(wildcard atlas/lattices/*.py atlas/solver/*.py atlas/steady/*.py atlas/links/*.py)
# the criterion interface and registry: every criterion cube depends on them
CRIT_COMMON := $(wildcard atlas/criteria/__init__.py atlas/criteria/base.py atlas/criteria/registry.py)
BRITTLE_SRC := $(wildcard atlas/criteria/brittle.py)
ADMISSIBILITY_SRC := $(CRIT_COMMON) $(wildcard atlas/criteria/intervals.py)
PLOTTING_SRC := $(wildcard atlas/plotting/*.py atlas/plotting/*.mplstyle)

PROFILES_NC := $(OUT)/profiles.nc
ADMISSIBILITY_NC := $(OUT)/admissibility.nc
FIGURES_STAMP := $(OUT)/figures/.stamp

# The cube targets are NetCDF files: --store netcdf whatever the configuration's [output] store
# says (a Zarr store is a directory; `atlas run --store zarr` writes those)
STAGE = $(ATLAS) stage $(1) --config $(CONFIG) --output-dir $(OUT) --store netcdf $(RUNFLAGS)

# --- criterion cubes, from the registry -----------------------------------------------------
# `atlas list-criteria --make` writes, for the configured criteria, CRITERIA_CUBES (one
# $(OUT)/<name>.nc each) and each cube's extra prerequisites: the source files of its
# criterion's module (and of the atlas.criteria modules it uses). make rebuilds this file when
# the configuration or the registry changes and then rereads the Makefile. Only goals that need
# cubes read it (so `make help` or `make test` never run the registry).
CRITERIA_MK := $(OUT)/.criteria.mk
NEEDS_CUBES := $(filter-out help venv test lint check docs clean bench verify verify-quick atlas-quick stability-quick stability-double-chain,$(or $(MAKECMDGOALS),help))
ifneq ($(and $(NEEDS_CUBES),$(CONFIG_FOUND)),)
include $(CRITERIA_MK)
endif
# (the temporary files are per process, $$$$: two makes started at once both remake these
# files before either can take the output directory's lock, and with one shared name one's mv
# took the other's file: "mv: cannot stat 'outputs/.criteria.mk.tmp'", exit 2)
$(CRITERIA_MK): $(CFG_STAMP) atlas/criteria/registry.py | $(VENV_DEP)
	@mkdir -p $(@D)
	@$(ATLAS) list-criteria --make --config $(CONFIG) > $@.$$$$.tmp && mv $@.$$$$.tmp $@ \
		|| { rm -f $@.$$$$.tmp; exit 1; }

CUBES := $(PROFILES_NC) $(CRITERIA_CUBES) $(ADMISSIBILITY_NC)

# --- cubes (file targets) -------------------------------------------------------------------
$(PROFILES_NC): $(CFG_STAMP) atlas/pipeline/stages/profiles.py $(CORE_SRC) $(BRITTLE_SRC) $(INFRA_SRC) | $(VENV_DEP)
	$(call STAGE,profiles)

# every criterion through the one generic stage (atlas/pipeline/stages/criterion.py)
$(OUT)/%.nc: $(PROFILES_NC) $(CFG_STAMP) atlas/pipeline/stages/criterion.py $(CRIT_COMMON) $(INFRA_SRC) | $(VENV_DEP)
	$(call STAGE,$*)

$(ADMISSIBILITY_NC): $(PROFILES_NC) $(CRITERIA_CUBES) $(CFG_STAMP) atlas/pipeline/stages/admissibility.py \
		$(ADMISSIBILITY_SRC) $(INFRA_SRC) | $(VENV_DEP)
	$(call STAGE,admissibility)

# Figures read cubes only; the stamp records a successful render of all of them.
$(FIGURES_STAMP): $(CUBES) atlas/pipeline/stages/figures.py $(PLOTTING_SRC) | $(VENV_DEP)
	$(ATLAS) figures --output-dir $(OUT)
	@mkdir -p $(@D) && touch $@

# A cube that exists but cannot be opened (truncated by a full disk, overwritten, ...) is remade:
# its timestamp says nothing about its content. One netCDF4 open per existing cube (~0.3 s).
# Checked after CUBES is complete (the criteria cubes come from $(CRITERIA_MK)). A bad cube gets
# the prerequisite FORCE rather than .PHONY: make skips the implicit-rule search for phony
# targets, so a phony criterion cube would lose its recipe (the pattern rule above).
CUBE_CHECK = $(BIN)/python -c 'exec("import sys, netCDF4\nfor p in sys.argv[1:]:\n    try:\n        netCDF4.Dataset(p).close()\n    except Exception:\n        print(p)")'
BAD_CUBES := $(if $(and $(wildcard $(BIN)/python),$(wildcard $(CUBES))),$(shell $(CUBE_CHECK) $(wildcard $(CUBES)) 2>/dev/null))
ifneq ($(strip $(BAD_CUBES)),)
$(info make: unreadable cube(s) $(BAD_CUBES): rebuilding)
$(BAD_CUBES): FORCE
endif
.PHONY: FORCE
FORCE:

# --- aggregates (phony) ---------------------------------------------------------------------
cubes: $(CUBES)  ## build the cubes only (CONFIG=..., OUT=..., RUNFLAGS=...)

figures: $(FIGURES_STAMP)  ## render the figures from the cubes

# `make atlas` builds whatever is out of date in one process: `make -n` (make's own dependency
# logic above: configuration content, each stage's code, unreadable cubes) names the stale
# stages and whether the figures are stale, and one `atlas run --stages ... [--figures]` builds
# them (one interpreter, one pool of forked workers, each input cube read once), instead of
# one interpreter, worker pool and cube reading per stage. The file targets stay for partial
# rebuilds (`make outputs/incubation.nc`, `make cubes`, `make figures`).
# (PLAN_MAKE is $(MAKE) expanded once here: a recipe that names $(MAKE) would run even under
# `make -n atlas`, which must only print what it would do)
# One `make atlas` at a time per output directory: a second one waits (saying so) and then plans
# against what the first built, instead of building the same stages again (`atlas run` itself
# also takes OUT/.atlas.lock, for direct use and the file targets).
PLAN_MAKE := $(MAKE)
ATLAS_PLAN = $(PLAN_MAKE) -n --no-print-directory $(FIGURES_STAMP) CONFIG=$(CONFIG) OUT=$(OUT)
OUT_LOCK := $(OUT)/.make.lock
atlas: $(CFG_STAMP) | $(VENV_DEP)  ## build every cube and figure from CONFIG (default: embedded config)
	@mkdir -p $(OUT); $(call LOCKED,$(OUT_LOCK),another make atlas in $(OUT)); \
	plan=$$($(ATLAS_PLAN)) || { echo "$$plan" >&2; exit 2; }; \
	stages=$$(sed -n 's|^.*/atlas stage \([^ ]*\) .*|\1|p' <<< "$$plan" | tr '\n' ' '); \
	figures=$$(grep -q -- '/atlas figures ' <<< "$$plan" && echo --figures); \
	if [ -z "$$stages$$figures" ]; then echo "make: atlas in $(OUT) is up to date"; exit 0; fi; \
	echo "$(ATLAS) run --config $(CONFIG) --output-dir $(OUT) --store netcdf $(RUNFLAGS) --stages $$stages$$figures"; \
	$(ATLAS) run --config $(CONFIG) --output-dir $(OUT) --store netcdf $(RUNFLAGS) --stages $$stages$$figures \
	&& { [ -z "$$figures" ] || { mkdir -p $(dir $(FIGURES_STAMP)) && touch $(FIGURES_STAMP); }; }

atlas-quick: | $(STAMP)  ## small-grid atlas in outputs/quick (atlas/configs/quick.toml)
	$(MAKE) --no-print-directory atlas CONFIG=$(QUICK_CONFIG) OUT=$(OUT)/quick

# --- time-domain simulation (atlas/simulation): verify and the regime atlas -----------------
# VERIFYFLAGS / REGIMEFLAGS choose the executor: --processes N (default 2), --workers N (dask
# LocalCluster), --scheduler ADDRESS, --serial.
SIM_SRC := $(wildcard atlas/simulation/*.py) atlas/cubes/schema.py atlas/cubes/io.py \
	atlas/core/parallel.py $(wildcard atlas/criteria/*.py)
VERIFYFLAGS ?= --processes 2
REGIMEFLAGS ?= --processes 2
SIMULATION_NC := $(OUT)/simulation.nc
$(SIMULATION_NC): pipelines/verify.py $(SIM_SRC) $(CORE_SRC) atlas/plotting/verification.py | $(STAMP)
	$(BIN)/python -m pipelines.verify --out $@ $(VERIFYFLAGS)

verify: $(SIMULATION_NC)  ## time-domain check of the atlas (N = 2000, every criterion with a kernel) -> outputs/simulation.nc

verify-quick: | $(STAMP)  ## quick time-domain check (9 runs) -> outputs/quick/simulation.nc
	$(BIN)/python -m pipelines.verify --quick --out $(OUT)/quick/simulation.nc $(VERIFYFLAGS)

REGIMES_NC := $(OUT)/regimes.nc
$(REGIMES_NC): pipelines/regimes.py pipelines/verify.py $(SIM_SRC) $(CORE_SRC) atlas/plotting/regimes.py | $(STAMP)
	$(BIN)/python -m pipelines.regimes --out $@ $(REGIMEFLAGS)

regimes: $(REGIMES_NC)  ## regime atlas (which admissible states the chain reaches) -> outputs/regimes.nc

regimes-resume: | $(STAMP)  ## continue an interrupted regime campaign (runs kept in outputs/regimes_runs)
	$(BIN)/python -m pipelines.regimes --resume --out $(REGIMES_NC) $(REGIMEFLAGS)

regimes-quick: | $(STAMP)  ## small regime campaign -> outputs/quick/regimes.nc
	$(BIN)/python -m pipelines.regimes --quick --out $(OUT)/quick/regimes.nc $(REGIMEFLAGS)

# --- stability map (pipelines/stability.py) -------------------------------------------------
# The steady states perturbed in the simulator (atlas.simulation.stability). The figure is drawn
# over the admissibility maps (built first if missing); a regime atlas, where there is one, is
# cross-checked (a newer regimes.nc rebuilds the map). STABILITYFLAGS choose the executor.
STABILITYFLAGS ?= --processes 2
STABILITY_NC := $(OUT)/stability.nc
$(STABILITY_NC): pipelines/stability.py pipelines/regimes.py pipelines/verify.py $(SIM_SRC) $(CORE_SRC) \
		atlas/plotting/stability.py $(wildcard $(REGIMES_NC)) | $(ADMISSIBILITY_NC) $(STAMP)
	$(BIN)/python -m pipelines.stability --out $@ --regimes $(REGIMES_NC) \
		--admissibility $(ADMISSIBILITY_NC) $(STABILITYFLAGS)

stability: $(STABILITY_NC)  ## stability map of the admissible steady states -> outputs/stability.nc

stability-resume: | $(STAMP)  ## continue an interrupted stability map (runs kept in outputs/stability_runs)
	$(BIN)/python -m pipelines.stability --resume --out $(STABILITY_NC) --regimes $(REGIMES_NC) \
		--admissibility $(ADMISSIBILITY_NC) $(STABILITYFLAGS)

stability-quick: | $(STAMP)  ## small stability map (5 states) -> outputs/quick/stability.nc
	$(BIN)/python -m pipelines.stability --quick --out $(OUT)/quick/stability.nc --regimes none \
		--admissibility $(ADMISSIBILITY_NC) $(STABILITYFLAGS)

stability-double-chain: | $(STAMP)  ## double chain's states from rest, kicked -> outputs/stability_double_chain.nc
	$(BIN)/python -m pipelines.stability_double_chain --out $(OUT)/stability_double_chain.nc

# --- swept lattice (pipelines/lattice_sweep.py) ------------------
SWEEPFLAGS ?= --processes 2
.PHONY: lattice-sweep
lattice-sweep: | $(STAMP)  ## swept chain(gamma, beta) atlases -> outputs/{gamma,beta}_sweep/, figures/lattice_sweep
	$(BIN)/python -m pipelines.lattice_sweep --config atlas/configs/gamma_sweep.toml $(SWEEPFLAGS)
	$(BIN)/python -m pipelines.lattice_sweep --config atlas/configs/beta_sweep.toml $(SWEEPFLAGS) \
		--with outputs/gamma_sweep/lattice_sweep.nc --figure outputs/figures/lattice_sweep

# BASE: the commit measured as "before" in the same run (default: benchmarks.DEFAULT_BASE);
# BENCHFLAGS: e.g. --long (sweeps, regimes, the suite: an hour), --only NAME,..., --quick
BENCHFLAGS ?=
bench: $(STAMP)  ## benchmarks, before and after in one run -> outputs/bench/report.{json,md}
	$(BIN)/python -m benchmarks $(if $(BASE),--base $(BASE)) $(BENCHFLAGS)
