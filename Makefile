# Two commands do everything on a fresh machine:
#   make demo   set up, fly the default encounter, run the smoke campaign, write its report
#   make test   set up and run the test suite (what CI runs)
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
ENCSIM  = $(VENV)/bin/encsim
STAMP   = $(VENV)/.encsim-installed

.PHONY: setup demo test test-fast bench clean

$(STAMP): pyproject.toml scripts/ensure_system_deps.sh
	bash scripts/ensure_system_deps.sh
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(ENCSIM) run paper_close
	$(ENCSIM) campaign smoke --out results
	$(ENCSIM) report results/smoke

test: $(STAMP)
	$(PY) -m pytest -q

test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

bench: $(STAMP)
	for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b | tail -1; done

clean:
	rm -rf $(VENV) .cache .pytest_cache .hypothesis *.egg-info
