# trajpred: make run | make test | make table2 ...
PYTHON ?= python
DATASETS ?= sim_highway,sim_round
SEEDS ?= 0
PRESET ?= sweep
OUT ?= outputs
# Extra Hydra overrides for every sweep job, e.g. OVERRIDES='trainer=gpu'
OVERRIDES ?=

.PHONY: install run test test-slow bench bench-data bench-model table1 table2 clean

# Install into the active environment unless trajpred is already importable from here.
install:
	@$(PYTHON) -c "import trajpred, lightning, torch_geometric, hydra, sumo" 2>/dev/null || \
		$(PYTHON) -m pip install -e '.[test]'

run: install
	$(PYTHON) run.py

test: install
	$(PYTHON) -m pytest -q

test-slow: install
	$(PYTHON) -m pytest -q -m slow

bench: bench-data bench-model

bench-data: install
	$(PYTHON) -m trajpred.bench.data

bench-model: install
	$(PYTHON) -m trajpred.bench.model

table1: install
	$(PYTHON) -m trajpred.sweep table1 --datasets $(DATASETS) --seeds $(SEEDS) --preset $(PRESET) --out $(OUT)/table1 $(OVERRIDES)

table2: install
	$(PYTHON) -m trajpred.sweep table2 --datasets $(DATASETS) --seeds $(SEEDS) --preset $(PRESET) --out $(OUT)/table2 $(OVERRIDES)

clean:
	rm -rf outputs multirun .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
