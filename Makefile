# exo_design: the chain from a fresh clone to the test suite and the PDF report.
#   make test     set up .venv and run the whole test suite
#   make report   set up .venv and the TeX packages, then build reports/design_report.pdf
#   make docs     set up .venv and build the documentation site in docs/_build/html
#   make bench    speed benchmarks (medians, side by side with their baselines)
#   make explore  open the interactive design explorer (notebooks/explore.py) in JupyterLab
#   make lint     ruff
#   make clean    remove .venv, reports and caches

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
REPORTS := reports
BUILD := $(REPORTS)/build
# The report's notebooks (NN_name.py, in order); notebooks/explore.py is interactive, not part of the PDF.
NOTEBOOKS := $(wildcard notebooks/[0-9][0-9]_*.py)
# pip's notes about find-links folders absent on this machine are noise; everything else is shown.
PIPFILTER := { grep -v "^WARNING: Location 'file://" || true; }
PACKAGE_FILES := $(shell find exo_design -name '*.py' -o -name '*.toml' -o -name '*.j2' -o -name '*.json' -o -name '*.urdf' 2>/dev/null)

.PHONY: all venv test report bench lint clean tex help explore docs bytecode FORCE
.DEFAULT_GOAL := help

help:
	@sed -n '2,9p' Makefile | sed 's/^# //'

# The virtual environment: created once, reinstalled when pyproject.toml changes.
$(STAMP): pyproject.toml
	@if [ ! -x $(PY) ]; then echo "==> Creating the virtual environment in $(VENV)"; $(PYTHON) -m venv $(VENV); fi
	@echo "==> Installing exo_design and its dependencies into $(VENV) (pip; a minute or two the first time)"
	@set -o pipefail; $(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip 2>&1 | $(PIPFILTER)
	@set -o pipefail; $(PY) -m pip install --quiet --disable-pip-version-check -e '.[notebooks,test,docs]' 2>&1 | $(PIPFILTER)
	@touch $@
	@echo "==> $(VENV) is ready"

venv: $(STAMP)

tex:
	@tools/ensure_tex.sh

# The package's bytecode, written once (this machine's Python is told not to write it, PYTHONDONTWRITEBYTECODE, so
# every process of the suite and the report would compile the package's source again: some 0.15 s each).
bytecode: $(STAMP)
	@$(PY) -m compileall -q exo_design > /dev/null

test: $(STAMP) bytecode
	@$(MAKE) --no-print-directory tex
	@tools/ensure_chromium.sh || echo "==> No browser: the explorer's browser test will be skipped, and say why"
	@echo "==> Running the test suite (pytest)"
	@$(PY) -m pytest -q

# The documentation site (Sphinx with MyST and myst-nb; offline, warnings are errors). The CLI reference, the file
# formats and the review notebooks' pages are generated at every build (docs/_ext/); the review pages show the
# outputs of the last `make report` (reports/build), and the notebooks' sources without one.
docs: $(STAMP)
	@echo "==> Building the documentation (Sphinx, warnings as errors) into docs/_build/html"
	@$(VENV)/bin/sphinx-build -q -W --keep-going -b html docs docs/_build/html
	@echo "==> Documentation ready: docs/_build/html/index.html"

lint: $(STAMP)
	@$(VENV)/bin/ruff check exo_design tests notebooks benchmarks docs

bench: $(STAMP)
	@echo "==> Running the benchmarks (medians beside their baselines; what each measures: benchmarks/run.py)"
	@$(PY) benchmarks/run.py --out $(REPORTS)/bench.json

# The report. `make report DESIGN=my.toml SCENARIOS="a.toml b.toml"` builds it for another design;
# BASELINE (default paper) is the design it is compared with (section "Design against baseline").
DESIGN ?= paper
BASELINE ?= paper
SCENARIOS ?= paper paper-no-adaptation nominal clinical
RUNS := $(REPORTS)/runs
PARAMS := $(BUILD)/params.txt
DESIGN_FILE := $(wildcard $(DESIGN))
SCENARIO_FILES := $(wildcard $(SCENARIOS))
EXECUTED := $(patsubst notebooks/%.py,$(BUILD)/%.ipynb,$(NOTEBOOKS))
# Notebook parameters (papermill): every notebook gets its own.
NB_01_model := -p fast False
NB_02_gains := -p design $(DESIGN) -p fast False
NB_03_closed_loop := -p design $(DESIGN) -p runs_dir $(RUNS) -p scenarios "$(SCENARIOS)" -p fast False
NB_04_safety := -p design $(DESIGN) -p runs_dir $(RUNS) -p fast False
CAMPAIGN ?= paper-tolerances
CAMPAIGN_RUNS ?= 100
NB_05_robustness := -p campaign $(CAMPAIGN) -p runs $(CAMPAIGN_RUNS) -p campaign_dir $(REPORTS)/campaign -p fast False
NB_06_device := -p design $(DESIGN) -p fast False
TUNE_RUNS ?= 100
# The requirement checks: both designs of the comparison (the shipped clinical-tuned beside the baseline when the
# design is the baseline), on the clinical requirements' held-out validation seed.
REQUIREMENTS ?= clinical
CHECK_SEED ?= 99
CHECKS := $(REPORTS)/check
# The section "Against the controllers exoskeletons run" (notebooks/10_laws.py) reads the checks of the paper's
# shipped tune and of the four baselines' (issue 43).
LAW_DESIGNS := clinical-tuned clinical-pd clinical-ct clinical-smc clinical-sl
CHECK_DESIGNS := $(sort $(DESIGN) $(BASELINE) $(if $(filter $(DESIGN),$(BASELINE)),clinical-tuned) $(LAW_DESIGNS))
NB_00_summary := -p design $(DESIGN) -p certificate $(REPORTS)/certificate.json -p audit $(REPORTS)/audit.json \
  -p runs_dir $(RUNS) -p check_dir $(CHECKS) -p requirements $(REQUIREMENTS) -p runs $(TUNE_RUNS) -p fast False
NB_07_compare := -p design $(DESIGN) -p baseline $(BASELINE) -p requirements $(REQUIREMENTS) -p check_dir $(CHECKS) \
  -p runs $(TUNE_RUNS) -p fast False
NB_08_arm := -p scenario second-arm -p baseline $(BASELINE) -p fast False
NB_09_patient := -p design $(DESIGN) -p fast False
NB_10_laws := -p requirements $(REQUIREMENTS) -p check_dir $(CHECKS) -p runs $(TUNE_RUNS) -p fast False
NB_11_appendix := -p fast False

# Changes only when DESIGN or SCENARIOS change, so that a second `make report` redoes nothing.
$(PARAMS): FORCE
	@mkdir -p $(BUILD)
	@echo "DESIGN=$(DESIGN) BASELINE=$(BASELINE) SCENARIOS=$(SCENARIOS) CAMPAIGN=$(CAMPAIGN) CAMPAIGN_RUNS=$(CAMPAIGN_RUNS)" \
	  "TUNE_RUNS=$(TUNE_RUNS) REQUIREMENTS=$(REQUIREMENTS) CHECK_SEED=$(CHECK_SEED)" > $@.tmp
	@if cmp -s $@.tmp $@; then rm $@.tmp; else mv $@.tmp $@; fi

$(REPORTS)/model_tables.md: $(STAMP) $(PACKAGE_FILES)
	@echo "==> Writing the model's reference tables into $(REPORTS)/"
	@$(VENV)/bin/exo-design tables --out $(REPORTS) > /dev/null

$(REPORTS)/audit.md: $(STAMP) $(PACKAGE_FILES)
	@echo "==> Auditing the model forms against the derivation from link data"
	@$(VENV)/bin/exo-design audit --json $(REPORTS)/audit.json --markdown $@ > /dev/null

# exo-design certify exits 1 for "not certified": that is a result for the report, not a failure.
$(REPORTS)/certificate.json: $(STAMP) $(PACKAGE_FILES) $(PARAMS) $(DESIGN_FILE)
	@echo "==> Certifying the design $(DESIGN)"
	@$(VENV)/bin/exo-design certify $(DESIGN) --json $@.tmp > /dev/null || [ $$? -eq 1 ]
	@mv $@.tmp $@

$(RUNS)/.done: $(STAMP) $(PACKAGE_FILES) $(PARAMS) $(DESIGN_FILE) $(SCENARIO_FILES)
	@mkdir -p $(RUNS)
	@for s in $(SCENARIOS); do \
	  echo "==> Simulating the scenario $$s"; \
	  $(VENV)/bin/exo-design simulate $$s --design $(DESIGN) --out $(RUNS)/$$(basename $$s .toml).nc --quiet > /dev/null || exit $$?; \
	done
	@touch $@

# exo-design check exits 1 for "fails the requirements": a result for the report, not a failure.
$(CHECKS)/.done: $(STAMP) $(PACKAGE_FILES) $(PARAMS) $(DESIGN_FILE) $(wildcard $(BASELINE))
	@rm -rf $(CHECKS) && mkdir -p $(CHECKS)
	@for d in $(CHECK_DESIGNS); do \
	  echo "==> Checking the design $$d against the requirements $(REQUIREMENTS) ($(TUNE_RUNS) runs, Dask)"; \
	  $(VENV)/bin/exo-design check $(REQUIREMENTS) $$d --runs $(TUNE_RUNS) --seed $(CHECK_SEED) --quiet \
	    --json $(CHECKS)/$$(basename $$d .toml).json > /dev/null || { rc=$$?; [ $$rc -eq 1 ] || exit $$rc; }; \
	done
	@touch $@

$(REPORTS)/campaign/summary.json: $(STAMP) $(PACKAGE_FILES) $(PARAMS)
	@echo "==> Running the campaign $(CAMPAIGN) ($(CAMPAIGN_RUNS) runs, Dask, all cores)"
	@rm -rf $(REPORTS)/campaign  # its inputs changed (that is why make reruns it): a resume would be refused
	@$(VENV)/bin/exo-design campaign $(CAMPAIGN) --out $(REPORTS)/campaign --set runs=$(CAMPAIGN_RUNS) --quiet > /dev/null

$(BUILD)/%.ipynb: notebooks/%.py $(STAMP) $(PACKAGE_FILES) $(PARAMS) $(RUNS)/.done $(REPORTS)/campaign/summary.json \
  $(REPORTS)/certificate.json $(REPORTS)/audit.md $(CHECKS)/.done
	@echo "==> Executing notebook $< (papermill)"
	@$(VENV)/bin/jupytext --quiet --to ipynb --output $(BUILD)/$*.source.ipynb $<
	@set -o pipefail; $(VENV)/bin/papermill --no-progress-bar --log-level WARNING --cwd . $(BUILD)/$*.source.ipynb \
	  $@.tmp.ipynb $(NB_$*) 2>&1 | { grep -v "Kernel is running over TCP without encryption" || true; }
	@mv $@.tmp.ipynb $@

$(REPORTS)/design_report.pdf: $(EXECUTED) $(REPORTS)/model_tables.md $(REPORTS)/audit.md $(REPORTS)/certificate.json
	@$(MAKE) --no-print-directory tex
	@echo "==> Rendering $@ (nbconvert, XeLaTeX)"
	@$(PY) -m exo_design.report $(BUILD) $@ --design "$(DESIGN)" --baseline "$(BASELINE)" --scenarios "$(SCENARIOS)"

report: bytecode $(REPORTS)/design_report.pdf
	@echo "==> Report ready: $(REPORTS)/design_report.pdf"

# The explorer: JupyterLab on the project, the explorer notebook paired (jupytext) and opened.
explore: $(STAMP)
	@echo "==> Opening the design explorer in JupyterLab (notebooks/explore.ipynb; Ctrl-C stops the server)"
	@$(VENV)/bin/jupytext --quiet --to ipynb --update --output notebooks/explore.ipynb notebooks/explore.py 2>/dev/null \
	  || $(VENV)/bin/jupytext --quiet --to ipynb --output notebooks/explore.ipynb notebooks/explore.py
	@$(VENV)/bin/jupyter lab --notebook-dir=. $(if $(filter 0,$(shell id -u)),--allow-root) notebooks/explore.ipynb

clean:
	rm -rf $(VENV) $(REPORTS)/build $(REPORTS)/runs $(REPORTS)/latex $(REPORTS)/*.pdf $(REPORTS)/*.md $(REPORTS)/*.json \
	  .pytest_cache .ruff_cache .hypothesis .cache docs/_build docs/_generated
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
