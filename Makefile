# trajpred: make run | make test | make table2 ...
PYTHON ?= python
DATASETS ?= sim_highway,sim_round
SEEDS ?= 0
PRESET ?= sweep
OUT ?= outputs
# Extra Hydra overrides for every sweep job, e.g. OVERRIDES='trainer=gpu'
OVERRIDES ?=
# LAUNCHER=slurm submits one cluster job per run (conf/hydra/launcher/slurm.yaml; pip install -e '.[cluster]')
LAUNCHER ?=
LAUNCHER_FLAG = $(if $(LAUNCHER),--launcher $(LAUNCHER),)

# ETH/UCY: the folder with one sub-folder per held-out scene (the shared copy when it is there).
ETH_UCY_DIR ?= $(abspath $(wildcard ../shared/data/eth_ucy))
ifneq ($(ETH_UCY_DIR),)
export ETH_UCY_DIR
endif
ETHUCY_SEEDS ?= 0,1,2
ETHUCY_PRESET ?= sweep
JOBS ?= 2
# PAPER=1 puts the published numbers beside ours
PAPER_FLAG = $(if $(filter 1,$(PAPER)),--paper,)

STUDY_DATASETS ?= sim_highway,sim_round
STUDY_SCENES ?= eth,hotel,univ,zara1,zara2
STUDY_SEEDS ?= 0,1,2
STUDY_PRESET ?= sweep

.PHONY: install run test test-slow bench bench-data bench-model table1 table2 ethucy study figures clean

# Install into the active environment unless trajpred is already importable from here.
install:
	@$(PYTHON) -c "import trajpred, lightning, torch_geometric, hydra, sumo, xxhash" 2>/dev/null || \
		$(PYTHON) -m pip install -e '.[test]'

run: install
	$(PYTHON) run.py

test: install
	$(PYTHON) -m pytest -q

test-slow: install
	$(PYTHON) -m pytest -q -m slow

# Each benchmark writes its JSON to $(BENCH_OUT); `make bench` ends with the goals table read from them.
# The model costs are measured as the throughput goals are stated: one thread, sim_highway shapes.
BENCH_OUT ?= $(OUT)/bench

bench: bench-data bench-model
	$(PYTHON) -m trajpred.bench.goals --data $(BENCH_OUT)/data.json --model $(BENCH_OUT)/model.json --threads $(BENCH_OUT)/threads.json

bench-data: install
	$(PYTHON) -m trajpred.bench.data --out $(BENCH_OUT)/data.json

bench-model: install
	$(PYTHON) -m trajpred.bench.model --threads 1 --data sim_highway --out $(BENCH_OUT)/model.json
	$(PYTHON) -m trajpred.bench.threads --out $(BENCH_OUT)/threads.json

table1: install
	$(PYTHON) -m trajpred.sweep table1 --datasets $(DATASETS) --seeds $(SEEDS) --preset $(PRESET) --out $(OUT)/table1 $(LAUNCHER_FLAG) $(OVERRIDES)

table2: install
	$(PYTHON) -m trajpred.sweep table2 --datasets $(DATASETS) --seeds $(SEEDS) --preset $(PRESET) --out $(OUT)/table2 $(LAUNCHER_FLAG) $(OVERRIDES)

ethucy: install
	$(PYTHON) -m trajpred.sweep ethucy --seeds $(ETHUCY_SEEDS) --preset $(ETHUCY_PRESET) --jobs $(JOBS) \
		--out $(OUT)/ethucy $(PAPER_FLAG) $(LAUNCHER_FLAG) threads=1 $(OVERRIDES)

# The model study (conf/experiment/study_*.yaml): each fix, >= 3 seeds, on the simulated data and ETH/UCY.
# Both sweeps run whatever the first's status (a run that did not finish makes a sweep exit 1); then the worse.
study: install
	status=0; \
	$(PYTHON) -m trajpred.sweep study --datasets $(STUDY_DATASETS) --seeds $(STUDY_SEEDS) --preset $(STUDY_PRESET) \
		--jobs $(JOBS) --out $(OUT)/study $(LAUNCHER_FLAG) threads=1 $(OVERRIDES) || status=1; \
	$(PYTHON) -m trajpred.sweep study --datasets eth_ucy --scenes $(STUDY_SCENES) --seeds $(STUDY_SEEDS) \
		--preset $(STUDY_PRESET) --jobs $(JOBS) --out $(OUT)/study $(LAUNCHER_FLAG) threads=1 $(OVERRIDES) || status=1; \
	exit $$status

# The README's figures (docs/figures): CV, Seq2Seq and the proposed model on the default data, FIG_SEEDS seeds.
FIG_SEEDS ?= 0,1,2
FIG_RUNS = $(OUT)/figures
figures: install
	$(PYTHON) -m trajpred.sweep table1 --rows cv,seq2seq,proposed --datasets sim_highway --seeds $(FIG_SEEDS) \
		--preset sweep --jobs $(JOBS) --out $(FIG_RUNS) threads=1 $(OVERRIDES)
	$(PYTHON) -m trajpred.runs.plot $(FIG_RUNS)/sim_highway/proposed/seed0 --scenes 1 --out docs/figures \
		--compare $(FIG_RUNS)/sim_highway/seq2seq/seed0 $(FIG_RUNS)/sim_highway/cv/seed0
	$(PYTHON) -m trajpred.runs.plot $(FIG_RUNS) --out docs/figures
	$(PYTHON) -m trajpred.report table1 $(FIG_RUNS) --figure --out docs/figures

clean:
	rm -rf outputs multirun .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
