PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench docs screenshots clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test,cluster,plot,data,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/python docs/demo.py --rrd demo.rrd

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_layer.py --sweep --identify --json bench.json
	$(BIN)/python benchmarks/bench_floor.py
	$(BIN)/python benchmarks/bench_commissioning.py

# the docs as a site, into site/; warnings fail the build
docs: $(STAMP)
	$(BIN)/pip install -q -e '.[docs]'
	$(BIN)/mkdocs build --strict

# the README's pictures: rerun's viewer headless (needs a Vulkan driver: apt-get install mesa-vulkan-drivers)
# and pneumanip.plots
screenshots: $(STAMP)
	$(BIN)/python docs/make_screenshots.py
	$(BIN)/python docs/make_recording_plot.py

clean:
	rm -rf $(VENV) *.rrd .pytest_cache bench.json site
