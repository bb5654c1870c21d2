# Two entry points, both self-contained on a machine with nothing but Python 3:
#   make demo  -> creates .venv, installs acc_sumo, runs the paper's ACC study in SUMO
#                 (experiments/paper_acc.toml -> results/paper_acc/{metrics,summary}.csv,
#                 report.html, report.md and, with chromium on PATH, report.png: the
#                 report `acc-sumo report DIR` writes) and the domain-of-attraction study
#                 (results/paper_doa, with its report too)
#   make test  -> same set-up, runs the test suite (pytest, ruff, mypy)
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: test demo lint clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

demo: $(STAMP)
	$(BIN)/acc-sumo run experiments/paper_acc.toml --out results/paper_acc
	$(BIN)/acc-sumo run experiments/paper_doa.toml --out results/paper_doa

lint: $(STAMP)
	$(BIN)/ruff check acc_sumo tests
	$(BIN)/mypy

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
