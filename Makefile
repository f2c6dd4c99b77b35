# Everything a fresh machine needs: `make run` (default experiment end to end) and `make test`.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
EXP    ?= tapdance-small
STAMP  := $(VENV)/.installed

export RERUN_ANALYTICS := false
export MPLBACKEND := Agg

.PHONY: run test status clean setup bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	-$(BIN)/rerun analytics disable >/dev/null 2>&1
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/pipeline run $(EXP)

status: $(STAMP)
	$(BIN)/pipeline status $(EXP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/sqp_convergence.py

clean: $(STAMP)
	$(BIN)/pipeline clean
