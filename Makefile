# The two commands of the README: `make lab` (the workbench in JupyterLab) and `make test`.
VENV   := .venv
STAMP  := $(VENV)/.installed
ROOT   := $(if $(filter 0,$(shell id -u)),--allow-root,)
PYTEST_ARGS ?=

.PHONY: lab test test-slow bench demo setup clean

$(STAMP): pyproject.toml scripts/setup.sh
	bash scripts/setup.sh

setup: $(STAMP)

lab: $(STAMP)
	$(VENV)/bin/jupyter lab --ServerApp.ip=127.0.0.1 --no-browser $(ROOT) notebooks/

test: $(STAMP)
	$(VENV)/bin/python -m pytest $(PYTEST_ARGS)

test-slow: $(STAMP)
	$(VENV)/bin/python -m pytest -m slow $(PYTEST_ARGS)

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/bench_design.py

demo: $(STAMP)
	$(VENV)/bin/workbench check square
	$(VENV)/bin/workbench design square --out out/poses.csv --mesh out/column.glb --json out/design.json

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
