# exo_design: the chain from a fresh clone to the test suite and the PDF report.
#   make test     set up .venv and run the whole test suite
#   make report   set up .venv and the TeX packages, then build reports/design_report.pdf
#   make bench    speed benchmarks (medians, side by side with their baselines)
#   make lint     ruff
#   make clean    remove .venv, reports and caches

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
REPORTS := reports
BUILD := $(REPORTS)/build
NOTEBOOKS := $(wildcard notebooks/*.py)
# pip's notes about find-links folders absent on this machine are noise; everything else is shown.
PIPFILTER := { grep -v "^WARNING: Location 'file://" || true; }
PACKAGE_FILES := $(shell find exo_design -name '*.py' -o -name '*.toml' 2>/dev/null)

.PHONY: all venv test report bench lint clean tex help
.DEFAULT_GOAL := help

help:
	@sed -n '2,7p' Makefile | sed 's/^# //'

# The virtual environment: created once, reinstalled when pyproject.toml changes.
$(STAMP): pyproject.toml
	@if [ ! -x $(PY) ]; then echo "==> Creating the virtual environment in $(VENV)"; $(PYTHON) -m venv $(VENV); fi
	@echo "==> Installing exo_design and its dependencies into $(VENV) (pip; a minute or two the first time)"
	@set -o pipefail; $(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip 2>&1 | $(PIPFILTER)
	@set -o pipefail; $(PY) -m pip install --quiet --disable-pip-version-check -e '.[notebooks,test]' 2>&1 | $(PIPFILTER)
	@touch $@
	@echo "==> $(VENV) is ready"

venv: $(STAMP)

tex:
	@tools/ensure_tex.sh

test: $(STAMP)
	@echo "==> Running the test suite (pytest)"
	@$(PY) -m pytest -q

lint: $(STAMP)
	@$(VENV)/bin/ruff check exo_design tests notebooks benchmarks
	@$(VENV)/bin/ruff format --check exo_design tests notebooks benchmarks || true

bench: $(STAMP)
	@echo "==> Running the benchmarks (medians; see benchmarks/README.md)"
	@$(PY) benchmarks/run.py --out $(REPORTS)/bench.json

# The report: model reference tables, then the notebooks executed and rendered to one PDF.
$(REPORTS)/model_tables.md: $(STAMP) $(PACKAGE_FILES)
	@echo "==> Writing the model's reference tables into $(REPORTS)/"
	@$(VENV)/bin/exo-design tables --out $(REPORTS)

$(REPORTS)/audit.md: $(STAMP) $(PACKAGE_FILES)
	@echo "==> Auditing the model forms against the derivation from link data"
	@$(VENV)/bin/exo-design audit --json $(REPORTS)/audit.json --markdown $@ > /dev/null

$(REPORTS)/certificate_paper.json: $(STAMP) $(PACKAGE_FILES)
	@echo "==> Certifying the shipped design 'paper'"
	@$(VENV)/bin/exo-design certify paper --json $@ > /dev/null

$(BUILD)/%.ipynb: notebooks/%.py $(STAMP) $(PACKAGE_FILES)
	@mkdir -p $(BUILD)
	@echo "==> Executing notebook $< (papermill)"
	@$(VENV)/bin/jupytext --quiet --to ipynb --output $(BUILD)/$*.source.ipynb $<
	@$(VENV)/bin/papermill --log-level WARNING $(BUILD)/$*.source.ipynb $@.tmp -p fast False
	@mv $@.tmp $@

$(REPORTS)/design_report.pdf: $(patsubst notebooks/%.py,$(BUILD)/%.ipynb,$(NOTEBOOKS)) $(REPORTS)/model_tables.md \
		$(REPORTS)/audit.md $(REPORTS)/certificate_paper.json
	@$(MAKE) --no-print-directory tex
	@echo "==> Rendering $@ (nbconvert, XeLaTeX)"
	@$(PY) -m exo_design.report $(BUILD) $@

report: $(REPORTS)/design_report.pdf
	@echo "==> Report ready: $(REPORTS)/design_report.pdf"

clean:
	rm -rf $(VENV) $(REPORTS)/build $(REPORTS)/*.pdf $(REPORTS)/*.md $(REPORTS)/*.json .pytest_cache .ruff_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
