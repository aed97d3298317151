# Two commands do all set-up on a fresh machine:
#   make run    one MuJoCo AutoBag trial (writes runs/demo/)
#   make test   the test suite
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
PYTHON ?= python3

.PHONY: install deps run test lint bench docs clean

# System packages: Graphviz renders `autobag-bt dot -o x.png` and the report's trees; EGL (Mesa) renders MuJoCo
# offscreen; Chromium opens `autobag-bt report` pages in tests/trial/test_report.py (which skips without it unless root).
# As root, whatever is missing is installed; otherwise make says what to install (and stops only without Graphviz).
deps:
	@missing=""; \
	command -v dot >/dev/null 2>&1 || missing="graphviz libegl1 libgl1-mesa-dri"; \
	command -v chromium >/dev/null 2>&1 || missing="$$missing chromium"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq $$missing >/dev/null; \
	  elif ! command -v dot >/dev/null 2>&1; then echo "Graphviz 'dot' missing: sudo apt-get install $$missing" >&2; exit 1; \
	  else echo "Chromium missing (the report's browser test skips): sudo apt-get install chromium" >&2; fi; \
	fi

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[mujoco,learn,yumi,ray,dev]'
	touch $@

install: deps $(STAMP)

# A trial that ends without success (exit 1) is a result, not a broken set-up: make
# reports it and succeeds; bad input (2) or a crash still fails the target.
run: install
	@MUJOCO_GL=egl $(VENV)/bin/autobag-bt run trees/autobag.yaml --backend mujoco \
	  --bag train1 --tier 1 --seed 0 --out runs/demo --overwrite; rc=$$?; \
	  if [ $$rc -eq 1 ]; then echo "make run: the trial ended without success (see runs/demo/result.json)"; \
	  elif [ $$rc -ne 0 ]; then exit $$rc; fi

# pytest-xdist spreads the tests over the machine's cores (at most 8 workers; --dist
# worksteal keeps both busy to the end). Plain `pytest` still runs in one process.
test: install
	MUJOCO_GL=egl $(PY) -m pytest -q -n auto --maxprocesses 8 --dist worksteal

lint: install
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check . && $(VENV)/bin/lint-imports

bench: install
	$(PY) benchmarks/tick_overhead.py

docs: install
	$(VENV)/bin/autobag-bt nodes --markdown > docs/nodes.md
	$(VENV)/bin/autobag-bt nodes --parameters > docs/parameters.md

clean:
	rm -rf $(VENV) runs .pytest_cache
