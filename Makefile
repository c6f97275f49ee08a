# The few commands a user types. Every target creates the virtual environment it needs.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
EXPERIMENT ?= quick

.PHONY: reproduce paper reference test test-fast golden lint bench report ui clean help

help:
	@echo "make reproduce   quick reproduction: sweep (experiment=$(EXPERIMENT)) -> MLflow (sqlite) -> PDF report"
	@echo "make paper       the paper sweep (experiment=paper, hours) -> MLflow -> reports/paper.pdf; run again to resume"
	@echo "make reference   after make paper: its report, tables, histories and speed floor -> reports/reference/"
	@echo "make test        lint, type-check and the whole test suite in $(VENV)"
	@echo "make test-fast   the same without tests marked slow"
	@echo "make golden      rewrite tests/golden/histories.json (after a change meant to move numbers)"
	@echo "make bench       speed figures -> reports/bench.json"
	@echo "make report      rebuild the PDF report of experiment $(EXPERIMENT) from MLflow"
	@echo "make ui          MLflow UI on the local store (http://127.0.0.1:5000)"

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,ray,server]'
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy eant2 baselines

test: lint
	$(BIN)/python -m pytest

test-fast: lint
	$(BIN)/python -m pytest -m "not slow"

golden: $(STAMP)
	$(BIN)/python -m tests.golden --write

bench: $(STAMP)
	$(BIN)/python -m pipelines.bench --out reports/bench.json

reproduce: $(STAMP)
	$(BIN)/python -m eant2.tasks.visual_servoing --summary
	$(BIN)/python -m pipelines.run -m experiment=$(EXPERIMENT) hydra/launcher=joblib
	$(BIN)/python -m pipelines.report tracking.experiment_name=$(EXPERIMENT) select.parent_run_id=latest
	@echo "reproduce: report in reports/$(EXPERIMENT).pdf; runs in mlflow.db (make ui)"

# The paper sweep (conf/experiment/paper.yaml: 30 jobs), then the fixed-topology ablation (5
# jobs, its budget and size from the sweep's EANT2 runs: pipelines/budget.py), each in a fixed
# directory with resume=true: run again after an interruption and it continues every unfinished
# job where it stopped (finished jobs stay as they are, jobs never started start now); then the
# report of experiment paper. pipelines.sweeptime adds each stretch's wall time and load to
# $(PAPER_TIME) (end to end across interruptions: python -m pipelines.sweeptime --summary FILE).
PAPER_SWEEP ?= multirun/paper
PAPER_TIME ?= reports/paper-sweep-time.json
ABLATION_SWEEP ?= multirun/paper_ablation
ABLATION_TIME ?= reports/paper-ablation-time.json
PAPER_JOBS = hydra/launcher=joblib hydra.launcher.n_jobs=2 resume=true
paper: $(STAMP)
	$(BIN)/python -m pipelines.sweeptime --log $(PAPER_TIME) -- \
		$(BIN)/python -m pipelines.run -m experiment=paper $(PAPER_JOBS) hydra.sweep.dir=$(PAPER_SWEEP)
	budget="$$($(BIN)/python -m pipelines.budget)" && \
	$(BIN)/python -m pipelines.sweeptime --log $(ABLATION_TIME) -- \
		$(BIN)/python -m pipelines.run -m experiment=paper run=fixed_cmaes 'seed=range(5)' $$budget \
		$(PAPER_JOBS) hydra.sweep.dir=$(ABLATION_SWEEP)
	$(BIN)/python -m pipelines.report tracking.experiment_name=paper select.dataset=v2
	@echo "paper: report in reports/paper.pdf; runs in mlflow.db (make ui)"

# After `make paper`: its report (pages as PNG too), summary, Markdown tables and thinned
# histories into $(REFERENCE), the ablation's budget, the floor of the sweep as it ran against its
# measured wall time, and the facts of $(REFERENCE)/README.md from all of these.
REFERENCE ?= reports/reference
reference: $(STAMP)
	$(BIN)/python -m pipelines.report tracking.experiment_name=paper select.dataset=v2 \
		output_dir=$(REFERENCE) log_to_mlflow=false figures=true
	$(BIN)/python -m pipelines.budget --json > $(REFERENCE)/budget.json
	$(BIN)/python -m pipelines.bench.sweepfloor --experiment paper --sweep-dir $(PAPER_SWEEP) \
		--time $(PAPER_TIME) --out $(REFERENCE)/floor.json
	$(BIN)/python -m pipelines.report.reference $(REFERENCE) --time $(PAPER_TIME) \
		--ablation-time $(ABLATION_TIME)

report: $(STAMP)
	$(BIN)/python -m pipelines.report tracking.experiment_name=$(EXPERIMENT)

ui: $(STAMP)
	$(BIN)/mlflow ui --backend-store-uri sqlite:///mlflow.db --host 127.0.0.1 --port 5000

clean:
	rm -rf $(VENV) outputs multirun .pytest_cache .mypy_cache .ruff_cache
