# The few commands a user types. Every target creates the virtual environment it needs.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
EXPERIMENT ?= quick

.PHONY: reproduce test test-fast golden lint bench report ui clean help

help:
	@echo "make reproduce   quick reproduction: sweep (experiment=$(EXPERIMENT)) -> MLflow (sqlite) -> PDF report"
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

report: $(STAMP)
	$(BIN)/python -m pipelines.report tracking.experiment_name=$(EXPERIMENT)

ui: $(STAMP)
	$(BIN)/mlflow ui --backend-store-uri sqlite:///mlflow.db --host 127.0.0.1 --port 5000

clean:
	rm -rf $(VENV) outputs multirun .pytest_cache .mypy_cache .ruff_cache
