# The two commands of the README: `make lab` (the workbench in JupyterLab) and `make test`.
VENV   := .venv
STAMP  := $(VENV)/.installed
ROOT   := $(if $(filter 0,$(shell id -u)),--allow-root,)
PYTEST_ARGS ?=

.PHONY: lab test nbval test-slow bench demo setup clean

$(STAMP): pyproject.toml scripts/setup.sh
	bash scripts/setup.sh

setup: $(STAMP)

lab: $(STAMP)
	$(VENV)/bin/jupyter lab --ServerApp.ip=127.0.0.1 --no-browser $(ROOT) notebooks/

test: $(STAMP)
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)
	$(MAKE) --no-print-directory nbval

# Every notebook through nbval (fast mode), run from a copy so that their outputs stay out of
# the checkout.
nbval: $(STAMP)
	@tmp=$$(mktemp -d) && cp notebooks/*.ipynb $$tmp/ && \
	WORKBENCH_FAST=1 $(VENV)/bin/python -m pytest -c pyproject.toml --rootdir=. --nbval-lax -p no:cacheprovider $$tmp; \
	rc=$$?; rm -rf $$tmp; exit $$rc

test-slow: $(STAMP)
	$(VENV)/bin/python -m pytest -m slow $(PYTEST_ARGS)

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/bench_design.py

demo: $(STAMP)
	$(VENV)/bin/workbench check square
	$(VENV)/bin/workbench design square --out out/poses.csv --mesh out/column.glb --json out/design.json

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
