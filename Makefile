# roughcontact: `make demo` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
OUT    := out
export MPLBACKEND := Agg

.PHONY: demo figures test test-all bench lint clean install

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,dask,formats]'
	touch $(STAMP)

# The paper's five sections of the (synthetic) plateau-honed liner, summary on stderr.
demo: $(STAMP)
	mkdir -p $(OUT)
	$(BIN)/roughcontact solve sample_data/liner.h5 --config configs/paper-liner.toml \
		--fields --overwrite -o $(OUT)/liner.contact.nc
	$(BIN)/roughcontact plot $(OUT)/liner.contact.nc --section 0.4 -o $(OUT)/section.png --dpi 120 --overwrite -q
	$(BIN)/roughcontact plot $(OUT)/liner.contact.nc -o $(OUT)/overview.png --dpi 120 --overwrite -q
	$(BIN)/roughcontact sweep sample_data/liner.h5 --config configs/paper-liner.toml \
		--loads 1:50:log8 --overwrite -o $(OUT)/liner.sweep.nc -q
	$(BIN)/roughcontact plot $(OUT)/liner.sweep.nc -o $(OUT)/sweep.png --dpi 100 --overwrite -q
	$(BIN)/roughcontact solve sample_data/liner.h5 --config configs/paper-liner.toml \
		--areal --mean-pressure 10 --overwrite -o $(OUT)/liner.areal.nc
	$(BIN)/roughcontact plot $(OUT)/liner.areal.nc -o $(OUT)/areal.png --dpi 120 --overwrite -q
	$(BIN)/roughcontact solve sample_data/liner.h5 --config configs/paper-liner.toml \
		--sections 0.4 --stress --fields --overwrite -o $(OUT)/liner.stress.nc -q
	$(BIN)/roughcontact plot $(OUT)/liner.stress.nc --section 0.4 --stress -o $(OUT)/stress.png --dpi 120 --overwrite -q
	@echo "figures: $(OUT)/section.png $(OUT)/overview.png $(OUT)/sweep.png $(OUT)/areal.png $(OUT)/stress.png (make figures copies them to docs/img for the README)"

# The README's figures: the demo's, copied into the tracked docs/img (the demo itself
# writes only to $(OUT), so running it leaves the checkout clean).
figures: demo
	cp $(OUT)/section.png $(OUT)/overview.png $(OUT)/sweep.png $(OUT)/areal.png $(OUT)/stress.png docs/img/

# The suite on both cores (pytest-xdist; a file's tests stay on one worker, so module
# fixtures are built once). TEST_WORKERS=0 runs it in one process.
TEST_WORKERS ?= 2
PYTEST := $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test: $(STAMP)
	$(PYTEST)

# Everything, the slow hostile-input cases included (pyproject's addopts skip them).
test-all: $(STAMP)
	$(PYTEST) -m ""

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_solvers.py
	$(BIN)/python benchmarks/bench_pipeline.py
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_stress.py
	$(BIN)/python benchmarks/bench_areal.py
	@echo "(the 10 000 x 10 000 memory benchmark: $(BIN)/python benchmarks/bench_memory.py)"

lint: $(STAMP)
	$(BIN)/ruff check roughcli tests benchmarks scripts

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache .hypothesis *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
