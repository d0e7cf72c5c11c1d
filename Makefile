# posedyn — set-up, tests and the demonstration pipeline.
#   make demo   set up a virtual environment and run the whole chain on the shipped data,
#               then print the comparison table (build/comparison.md)
#   make paper  the whole chain under pipelines/paper.toml (the paper's method as printed,
#               every project addition off) in build/paper, then print its comparison and,
#               when make demo's runs exist, both chains side by side (build/paper-vs-demo.md)
#   make paper-scale, make layup-paper-scale  the paper's and the default chain on a task of
#               the paper's scale (53.5 s demo; pipelines/paper-scale.toml,
#               pipelines/layup-paper-scale.toml) in build/paper-scale, build/layup-paper-scale
#   make zigzag, make wiping  tasks of many strokes (a zig-zag layup, a wiping raster) in
#               build/zigzag and build/wiping: DS one stroke per pass against DMP and offline
#   make test   set up the environment if needed, run ruff, the test suite and the golden
#               check on reduced chains (build/ci and build/ci/paper, $(CI_REPEATS) repeats)
#   make lock   re-resolve requirements/lock.txt (exact versions with hashes) to the newest
#               versions pyproject.toml and requirements/pins.in allow
#   make test-latest  the suite and both golden checks in a scratch venv of the newest
#               allowed versions (build/latest), then the drift table against the lock
#   make docs   the documentation site (mkdocs.yml, docs/) in build/site, strict: a broken
#               link or API reference fails; make test runs it last
#   make mutate mutation testing of the core modules (mutmut, group by group, fast unit
#               tests only; build/mutate/), then print the score per module
# Stage targets depend on their input files and on the code that makes them, so a second
# `make demo` redoes nothing that is up to date and any change of the code redoes the chain.

PYTHON   ?= python3
VENV     ?= .venv
PY       := $(VENV)/bin/python
POSEDYN  := $(VENV)/bin/posedyn
STAMP    := $(VENV)/.installed
BUILD    ?= build
PIPELINE ?= pipelines/layup.toml
MOLD     := datasets/mold.stl
GOLDEN   ?= datasets/golden/metrics.toml
PAPER_PIPELINE := pipelines/paper.toml
PAPER_GOLDEN   := datasets/golden/metrics-paper.toml
PAPER_BUILD    := build/paper
# The paper compares DS, DMP (its two-group form, joint7) and offline playback.
PAPER_PLANNERS := ds dmp offline
SEED     ?= 1
REPEATS  ?= 10
CI_REPEATS ?= 2
MAKE_JOBS ?= $(shell nproc 2>/dev/null || echo 2)
PLANNERS  ?= ds dmp dmp-cartesian offline
SCENARIOS := nominal free-start interaction

# One BLAS thread per process: the repeats already use both cores, and OpenBLAS threads on
# a shared 2-core machine made small fits up to 15x slower.
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1

.PHONY: demo paper paper-scale layup-paper-scale test test-fast lint typecheck warm known-mutants mutate venv mold plans \
        runs golden-check golden-compare golden-update paper-golden-update golden-write clean \
        realistic zigzag wiping lock test-latest docs

# The code that makes the artefacts: a content hash of the package sources and of
# pyproject.toml names a stamp file in $(BUILD), and the first stage depends on it (the
# others on the first), so a change of the code makes the whole chain stale while a mere
# touch, a checkout of the same code or a new clone does not. compare --golden checks the
# same thing once more: every run records the package hash it was made by.
CODE_HASH  := $(shell find posedyn_cli -name '*.py' | LC_ALL=C sort | xargs sha256sum \
                | cat - pyproject.toml | sha256sum | cut -c1-16)
CODE_STAMP := $(BUILD)/.code-$(CODE_HASH)

$(CODE_STAMP):
	mkdir -p $(BUILD)
	rm -f $(BUILD)/.code-*
	touch $@

venv: $(STAMP)

# The environment is the lock's, exactly: every package (pip and the build backend too) at
# the version and with the hashes of requirements/lock.txt, installed without dependency
# resolution; then posedyn itself, editable, built without isolation from the locked
# setuptools; then a check that nothing else got in (docs/environment.md). A changed lock
# or pyproject.toml makes the venv anew, so no package of an older lock lingers.
LOCK        := requirements/lock.txt
LOCK_INPUTS := pyproject.toml requirements/tools.in requirements/pins.in
LOCK_EXTRAS := --extra test --extra sweep --extra mutate --extra robot

$(STAMP): pyproject.toml $(LOCK)
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else \
	  "posedyn needs Python >= 3.11 (MuJoCo 4 does); this is " + sys.version.split()[0] + \
	  ": make PYTHON=python3.11 ...")'
	$(PYTHON) -m venv --clear $(VENV)
	$(PY) -m pip install --quiet --no-deps --require-hashes -r $(LOCK)
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) scripts/check_env.py $(LOCK)
	touch $@

# Re-resolve the lock with uv (itself installed from requirements/lock-tool.txt, hashed):
# the newest versions pyproject.toml and requirements/pins.in allow, for Python 3.11 and
# later on every platform, one version of each package for all of them where one fits.
# LOCK_ARGS= (empty) keeps the present pins where they still fit.
LOCK_TOOL := build/lock-tool
LOCK_ARGS ?= --upgrade
lock:
	$(PYTHON) -m venv $(LOCK_TOOL)
	$(LOCK_TOOL)/bin/pip install --quiet --require-hashes -r requirements/lock-tool.txt
	$(LOCK_TOOL)/bin/uv pip compile $(LOCK_INPUTS) $(LOCK_EXTRAS) $(LOCK_ARGS) \
	  --generate-hashes --universal --fork-strategy fewest --python-version 3.11 \
	  --custom-compile-command "make lock" --quiet -o $(LOCK)

# The numba kernels of the cell (IK, sensor wrenches, state checks) and of the controllers
# (tip wrenches, commanded pose), before the first stage that simulates.
WARM_CELL := $(BUILD)/.numba-warm-cell-$(CODE_HASH)
$(WARM_CELL): | $(STAMP)
	mkdir -p $(BUILD)
	$(PY) -m posedyn_cli.sim.cell_jit
	$(PY) -c "from posedyn_cli.control.kernels import warm_up; warm_up()"
	touch $@

# ---------------------------------------------------------------- the chain (docs/architecture.md)
$(BUILD)/demo1.parquet: $(PIPELINE) $(MOLD) $(CODE_STAMP) | $(STAMP) $(WARM_CELL)
	$(POSEDYN) demo-record --pipeline $(PIPELINE) --stage 1 --seed $(SEED) -o $@

$(BUILD)/reference.parquet: $(BUILD)/demo1.parquet $(MOLD) $(PIPELINE)
	$(POSEDYN) normals $< --pipeline $(PIPELINE) -o $@

$(BUILD)/demo2.parquet: $(BUILD)/reference.parquet $(PIPELINE)
	$(POSEDYN) demo-record --pipeline $(PIPELINE) --stage 2 --seed $(SEED) --reference $< -o $@

# The warm step: compile the numba kernels of the DS once (or find them in numba's cache), so
# that the first fit and plan do not pay the compile; order-only, it never makes a model stale.
WARM := $(BUILD)/.numba-warm-$(CODE_HASH)
$(WARM): | $(STAMP)
	mkdir -p $(BUILD)
	$(PY) -m posedyn_cli.learning.ds_kernels
	touch $@

warm: $(WARM) $(WARM_CELL)

# DS_FIT_ARGS: more fit options for the DS (make zigzag: --strokes auto). The pipeline's
# [fit] table sets the DS's form (pipelines/paper.toml: the paper's; docs/paper-mode.md).
DS_FIT_ARGS ?=
$(BUILD)/model-ds.npz: $(BUILD)/demo2.parquet $(PIPELINE) $(CODE_STAMP) | $(WARM)
	$(POSEDYN) fit $< --method ds --pipeline $(PIPELINE) $(DS_FIT_ARGS) -o $@

$(BUILD)/model-dmp.npz: $(BUILD)/demo2.parquet $(CODE_STAMP)
	$(POSEDYN) fit $< --method dmp --dmp-variant joint7 -o $@

$(BUILD)/model-dmp-cartesian.npz: $(BUILD)/demo2.parquet $(CODE_STAMP)
	$(POSEDYN) fit $< --method dmp --dmp-variant cartesian -o $@

# Fig. 7's three kinematic simulations: from the demo start; from a displaced pose in free
# space; from a displaced pose, held still and later pushed away.
# The displaced start: 9 cm above and beside the demo's first pose, turned by 29 degrees.
FREE_START := 0.40,-0.15,0.21,-0.0563,-0.2836,-0.9124,-0.2896
$(BUILD)/plans/demo-start.parquet: $(BUILD)/model-ds.npz
	$(POSEDYN) plan $< -o $@

$(BUILD)/plans/free-start.parquet: $(BUILD)/model-ds.npz
	$(POSEDYN) plan $< --start=$(FREE_START) -o $@

$(BUILD)/plans/perturbed.parquet: $(BUILD)/model-ds.npz
	$(POSEDYN) plan $< --start=$(FREE_START) --perturb stop:4-6 \
	  --perturb push:9-10:0.03,0.03,0.03,0.2,0,0 -o $@

plans: $(BUILD)/plans/demo-start.parquet $(BUILD)/plans/free-start.parquet \
       $(BUILD)/plans/perturbed.parquet

# reproduce: every planner on every scenario, $(REPEATS) seeded repeats each.
model_for = $(if $(filter ds,$(1)),$(BUILD)/model-ds.npz,$(if $(filter dmp,$(1)),$(BUILD)/model-dmp.npz,$(if $(filter dmp-cartesian,$(1)),$(BUILD)/model-dmp-cartesian.npz,)))
kind_for = $(if $(filter dmp-cartesian,$(1)),dmp,$(1))

# A run directory is replaced whole by reproduce; its stamp beside it says it is complete.
# Runs that a safety stop aborted are kept (marked aborted) and shown apart by compare.
# All rows are one `reproduce-batch`: the $(REPEATS) repeats of every row are the tasks of
# one pool of worker processes (no core idles on the last repeats of a row), and each row
# gets exactly the directory `reproduce --repeats` would write. Rules are in terms of
# BUILD, PIPELINE, PLANNERS, SCENARIOS and REPEATS, so another chain (another pipeline into
# another BUILD) reuses them through a recursive make.
row_args = --row $(call kind_for,$(1)) $(2) $(or $(call model_for,$(1)),-) $(BUILD)/runs/$(1)-$(2)
RUN_MODELS := $(sort $(foreach p,$(PLANNERS),$(call model_for,$(p))))
RUN_STAMPS := $(foreach p,$(PLANNERS),$(foreach s,$(SCENARIOS),$(BUILD)/runs/$(p)-$(s).done))
RUN_DIRS   := $(RUN_STAMPS:.done=)

$(RUN_STAMPS) &: $(RUN_MODELS) $(BUILD)/demo2.parquet $(PIPELINE) $(CODE_STAMP)
	$(POSEDYN) reproduce-batch --pipeline $(PIPELINE) --demo $(BUILD)/demo2.parquet \
	  $(foreach p,$(PLANNERS),$(foreach s,$(SCENARIOS),$(call row_args,$(p),$(s)))) \
	  --repeats $(REPEATS) --allow-aborted --no-progress
	touch $(RUN_STAMPS)

runs: $(RUN_STAMPS)

$(BUILD)/comparison.md: $(RUN_STAMPS)
	$(POSEDYN) compare $(RUN_DIRS) -o $@ --csv $(BUILD)/comparison.csv \
	  --parquet $(BUILD)/comparison.parquet

# The chain's independent targets (the three fits, the plans beside the runs) run
# concurrently: a sub-make with one job per core ($(MAKE_JOBS)); the table is printed once.
demo: | $(STAMP)
	@$(MAKE) --no-print-directory -j$(MAKE_JOBS) plans $(BUILD)/comparison.md
	@cat $(BUILD)/comparison.md

# The paper's method as printed: the same chain under pipelines/paper.toml, 10 repeats.
paper: $(STAMP)
	$(MAKE) --no-print-directory BUILD=$(PAPER_BUILD) PIPELINE=$(PAPER_PIPELINE) \
	  PLANNERS="$(PAPER_PLANNERS)" $(PAPER_BUILD)/comparison.md
	@cat $(PAPER_BUILD)/comparison.md
	@if [ -d build/runs ]; then \
	  $(POSEDYN) compare $(PAPER_BUILD)/runs/*/ build/runs/*/ --side-by-side \
	    -o build/paper-vs-demo.md > /dev/null && echo "wrote build/paper-vs-demo.md"; fi

# The task at the paper's scale (docs/pipelines.md#paper-scale): make paper-scale runs
# pipelines/paper-scale.toml (paper.toml with a 53.5 s, 20-33 N demo, the free start and the
# operator's times of §3.2) in build/paper-scale, make layup-paper-scale the same scale tables
# on layup.toml in build/layup-paper-scale; the DS, the DMP and the offline playback, with
# interaction-ds (the paper's DS-run operator, Figs. 14-15) beside interaction (its DMP run's,
# Figs. 16-17). scripts/scale_table.py puts them beside make paper's and make demo's runs.
PAPER_SCALE_CHAINS    := paper-scale layup-paper-scale
PAPER_SCALE_SCENARIOS := nominal free-start interaction interaction-ds
$(PAPER_SCALE_CHAINS): $(STAMP)
	$(MAKE) --no-print-directory -j$(MAKE_JOBS) BUILD=build/$@ PIPELINE=pipelines/$@.toml \
	  PLANNERS="$(PAPER_PLANNERS)" SCENARIOS="$(PAPER_SCALE_SCENARIOS)" build/$@/comparison.md
	@cat build/$@/comparison.md

# ---------------------------------------------------------------- tests and golden metrics
test: $(STAMP)
	$(MAKE) --no-print-directory lint
	$(PY) -m pytest -q
	# the numba kernels once more as plain Python: the JIT must not change what they compute
	NUMBA_DISABLE_JIT=1 $(PY) -m pytest -q -p no:cacheprovider tests/test_diffeo.py \
	  tests/test_ds_step.py tests/test_diffeo_jit.py tests/test_fast_paths.py \
	  tests/test_cell_jit.py tests/test_control_kernels.py
	$(MAKE) --no-print-directory golden-check
	$(MAKE) --no-print-directory docs

lint: $(STAMP)
	$(VENV)/bin/ruff check posedyn_cli tests benchmarks datasets scripts
	$(VENV)/bin/ruff format --check posedyn_cli tests benchmarks datasets scripts
	$(PY) -m mypy

# mypy alone, with the [tool.mypy] settings of pyproject.toml (lint runs it too)
typecheck: $(STAMP)
	$(PY) -m mypy

# The tests not marked slow (tests/conftest.py marks the slow modules): a quick loop.
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

# Known one-line bugs reapplied one at a time on a copy of the tree: each must fail a test.
known-mutants: $(STAMP)
	$(PY) scripts/known_mutants.py

# The reduced chain (CI_REPEATS repeats in build/ci) checked against the golden metrics.
# The golden chains compute alike on every x86-64 CPU: numba compiles for a generic x86-64
# (not this host's vector units) and OpenBLAS runs its Nehalem (SSE4.2) kernels, not the
# ones it would pick for this CPU. The paper chain rings at its stability limit, and the
# host's own code paths (AVX2 here, AVX-512 elsewhere) round differently enough to change
# which of its runs stop (docs/environment.md). GOLDEN_ENV= (empty) checks with the host's.
GOLDEN_ENV ?= NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Nehalem
CI_BUILD ?= build/ci
golden-check: $(STAMP)
	$(GOLDEN_ENV) $(MAKE) --no-print-directory -j$(MAKE_JOBS) BUILD=$(CI_BUILD) \
	  REPEATS=$(CI_REPEATS) golden-compare
	$(GOLDEN_ENV) $(MAKE) --no-print-directory -j$(MAKE_JOBS) BUILD=$(CI_BUILD)/paper \
	  PIPELINE=$(PAPER_PIPELINE) PLANNERS="$(PAPER_PLANNERS)" GOLDEN=$(PAPER_GOLDEN) \
	  REPEATS=$(CI_REPEATS) golden-compare

golden-compare: $(RUN_STAMPS)
	$(POSEDYN) compare $(RUN_DIRS) -o $(BUILD)/golden-check.md --golden $(GOLDEN)

# The newest versions pyproject.toml allows (LATEST_PINS narrows one, e.g.
# LATEST_PINS='mujoco==4.2.0'), in a scratch venv: the suite and both golden checks, each
# run to its end whatever the other gave, then the drift of every golden metric from the
# locked environment's value (build/latest/drift.md). Not part of make test: it is what to
# run before moving the lock (docs/environment.md).
LATEST      ?= build/latest
LATEST_VENV := $(LATEST)/venv
LATEST_PINS ?=
test-latest:
	$(PYTHON) -m venv --clear $(LATEST_VENV)
	$(LATEST_VENV)/bin/pip install --quiet --upgrade pip
	$(LATEST_VENV)/bin/pip install --quiet --upgrade -e '.[test,sweep]' $(LATEST_PINS)
	touch $(LATEST_VENV)/.installed
	rm -rf $(LATEST)/ci
	status=0; \
	POSEDYN_UNLOCKED=1 $(LATEST_VENV)/bin/python -m pytest -q -p no:cacheprovider \
	  > $(LATEST)/pytest.log 2>&1 || status=1; tail -n 3 $(LATEST)/pytest.log; \
	$(GOLDEN_ENV) $(MAKE) --no-print-directory -j$(MAKE_JOBS) VENV=$(LATEST_VENV) \
	  BUILD=$(LATEST)/ci REPEATS=$(CI_REPEATS) golden-compare > $(LATEST)/golden.log 2>&1 \
	  || status=1; \
	$(GOLDEN_ENV) $(MAKE) --no-print-directory -j$(MAKE_JOBS) VENV=$(LATEST_VENV) \
	  BUILD=$(LATEST)/ci/paper \
	  PIPELINE=$(PAPER_PIPELINE) PLANNERS="$(PAPER_PLANNERS)" GOLDEN=$(PAPER_GOLDEN) \
	  REPEATS=$(CI_REPEATS) golden-compare >> $(LATEST)/golden.log 2>&1 || status=1; \
	$(LATEST_VENV)/bin/python scripts/drift_table.py --lock $(LOCK) -o $(LATEST)/drift.md \
	  $(GOLDEN)=$(LATEST)/ci $(PAPER_GOLDEN)=$(LATEST)/ci/paper || status=1; \
	exit $$status

# After an intended change of behaviour: rerun the full chain (10 repeats, under
# GOLDEN_ENV, in build/golden) and rewrite the golden file.
GOLDEN_BUILD ?= build/golden
golden-update: $(STAMP)
	$(GOLDEN_ENV) $(MAKE) --no-print-directory -j$(MAKE_JOBS) BUILD=$(GOLDEN_BUILD) \
	  golden-write

# The same for the paper chain.
paper-golden-update: $(STAMP)
	$(GOLDEN_ENV) $(MAKE) --no-print-directory -j$(MAKE_JOBS) BUILD=$(GOLDEN_BUILD)/paper \
	  PIPELINE=$(PAPER_PIPELINE) PLANNERS="$(PAPER_PLANNERS)" GOLDEN=$(PAPER_GOLDEN) \
	  golden-write

golden-write: $(BUILD)/comparison.md
	$(POSEDYN) compare $(RUN_DIRS) -o $(BUILD)/golden.md --write-golden $(GOLDEN)

# The whole chain in the realistic cell (pipelines/realistic.toml, docs/realistic-cell.md),
# in build/realistic; then the ideal-vs-realistic-vs-paper table (scripts/realistic_table.py).
realistic: $(STAMP)
	$(MAKE) --no-print-directory BUILD=build/realistic PIPELINE=pipelines/realistic.toml \
	  plans build/realistic/comparison.md
	@cat build/realistic/comparison.md

# Tasks of many strokes (docs/strokes.md): the zig-zag layup of pipelines/zigzag.toml and
# the wiping raster of pipelines/wiping.toml, each in build/NAME, the DS fitted one stroke
# per pass, against the DMP and the offline playback (which take the demo whole), nominal
# and under interaction.
STROKE_TASKS := zigzag wiping
STROKE_PLANNERS := ds dmp offline
$(STROKE_TASKS): $(STAMP)
	$(MAKE) --no-print-directory -j$(MAKE_JOBS) BUILD=build/$@ \
	  PIPELINE=pipelines/$@.toml PLANNERS="$(STROKE_PLANNERS)" \
	  SCENARIOS="nominal interaction" DS_FIT_ARGS="--strokes auto" \
	  plans build/$@/comparison.md
	@cat build/$@/comparison.md

# ---------------------------------------------------------------- documentation site
# mkdocs.yml over docs/ into build/site; --strict makes a broken link, anchor or API
# reference an error. The toolchain has its own hashed lock (requirements/docs-lock.txt,
# from requirements/docs.in) and its own venv, made once (the stamp); mkdocstrings reads
# the package's sources statically, so the docs venv holds none of posedyn's dependencies.
DOCS_VENV  := build/docs-venv
DOCS_LOCK  := requirements/docs-lock.txt
DOCS_STAMP := $(DOCS_VENV)/.installed

$(DOCS_STAMP): $(DOCS_LOCK)
	$(PYTHON) -m venv --clear $(DOCS_VENV)
	$(DOCS_VENV)/bin/pip install --quiet --no-deps --require-hashes -r $(DOCS_LOCK)
	touch $@

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(DOCS_VENV)/bin/mkdocs build --strict -d build/site

# ---------------------------------------------------------------- mutation testing
# MUTATE_GROUPS: a subset of [tool.posedyn-mutate.groups] (default all); MUTATE_ARGS=--keep
# reuses earlier results for unchanged functions.
MUTATE_GROUPS ?=
MUTATE_ARGS ?=
mutate: $(STAMP)
	$(PY) scripts/mutate.py $(MUTATE_ARGS) $(MUTATE_GROUPS)
	$(PY) scripts/mutation_score.py

clean:
	rm -rf $(BUILD)
