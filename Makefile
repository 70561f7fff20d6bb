# One-command set-up: every target creates the virtual environment first if needed.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install run test test-all lint perf clean

$(STAMP): pyproject.toml constraints.txt
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), sys.version' || \
		{ echo "need Python 3.11 (set PYTHON=/path/to/python3.11)"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q 'pip==26.3'
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)  ## the main job: the quickstart suite and its report
	$(VENV)/bin/bench run --suite quickstart --jobs 2

test: $(STAMP)  ## the CI test command (slow tests deselected)
	OMP_NUM_THREADS=1 $(PY) -m pytest -m "not slow" -q

test-all: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .

perf: $(STAMP)
	$(VENV)/bin/bench perf bcnd

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
