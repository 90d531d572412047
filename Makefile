# pairint: `make help` lists every target.
PY       ?= .venv/bin/python
PAIRINT  ?= .venv/bin/pairint
BACKBONE ?= none
STAGE    ?= 1
TRIALS   ?= 20
DATA     ?= demo
VIDEO    ?= ../shared/data/pets2009/vtest.avi
BOXES    ?= ../shared/data/pets2009/PETS2009-S2L1.xml
ARGS     ?=
# Stage 2 run folder: runs/demo/stage2 for BACKBONE=none (where `make infer` looks), runs/demo/stage2-mobilenetv3
# etc. for a backbone
BACKBONE_SUFFIX = $(if $(filter none,$(BACKBONE)),,-$(BACKBONE))
STAGE2_DIR = runs/$(DATA)/stage2$(BACKBONE_SUFFIX)
# Stage 1 has no backbone: ARGS=backbone.weights=PATH (or backbone.pretrained=false) goes to Stage 2 alone
STAGE1_ARGS = $(filter-out backbone.%,$(ARGS))
# checkpoints `make infer` runs (a sweep's retrained best: make infer STAGE1=runs/sweeps/.../best/best.ckpt)
STAGE1   ?= runs/$(DATA)/stage1/best.ckpt
STAGE2   ?= $(STAGE2_DIR)/best.ckpt
# ARGS=--check checks every command of a target and runs none: a Stage 2 check then names no Stage 1 checkpoint
# (the Stage 1 check before it trains nothing)
CHECKING = $(filter --check,$(ARGS))
UI_WORKERS ?= 1
# pytest-xdist workers (auto: one per core, at most 8; TEST_WORKERS=0 runs in this process), each torch and
# OpenCV on one thread: two workers of one thread each beat one of two threads (the README's test section)
TEST_WORKERS ?= auto
PYTEST = OMP_NUM_THREADS=1 $(PY) -m pytest -q -n $(TEST_WORKERS) --maxprocesses=8
UI_PORT  ?= 5000

.DEFAULT_GOAL := help
.PHONY: pretrained transfer help setup test lint test-all fuzz demo train train-stage1 train-stage2 ablation cv sweep ui infer bench clean-cache

help: ## list every target with one line each
	@grep -hE '^[a-zA-Z0-9_-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "}; {printf "  %-14s %s\n", $$1, $$2}'

setup: ## create .venv and install pairint with everything it needs (torch 2.14.1 first)
	test -x .venv/bin/python || python3 -m venv .venv
	.venv/bin/python -m pip install -q --upgrade pip
	.venv/bin/python -m pip install -q torch==2.14.1 torchvision==0.29.1
	.venv/bin/python -m pip install -q -e '.[dev]'

test: ## run the test suite (fast tests; slow ones are marked and deselected), one worker per core
	$(PYTEST) -m "not slow"

lint: ## ruff's bug rules (pyproject.toml; make test checks them too)
	.venv/bin/ruff check pairint tests scripts

test-all: ## run every test, slow ones included
	$(PYTEST)

fuzz: ## fuzz every reader with many more Hypothesis examples (tests/fuzz; FUZZ_EXAMPLES=1500 by default)
	HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -q tests/fuzz

demo: ## generate the synthetic demo scenes into data/demo
	$(PAIRINT) data demo $(ARGS)

train: ## train Stage 1 then Stage 2 on DATA (default demo) with BACKBONE (none, mobilenetv3, ...)
	$(if $(CHECKING),,$(PAIRINT) train stage2 --check data=$(DATA) backbone=$(BACKBONE) out=$(STAGE2_DIR) $(ARGS))
	$(PAIRINT) train stage1 data=$(DATA) out=runs/$(DATA)/stage1 $(STAGE1_ARGS)
	$(PAIRINT) train stage2 data=$(DATA) backbone=$(BACKBONE) $(if $(CHECKING),,stage1_checkpoint=runs/$(DATA)/stage1/best.ckpt) out=$(STAGE2_DIR) $(ARGS)

train-stage1: ## train Stage 1 only on DATA
	$(PAIRINT) train stage1 data=$(DATA) out=runs/$(DATA)/stage1 $(STAGE1_ARGS)

train-stage2: ## train Stage 2 only on DATA with BACKBONE
	$(PAIRINT) train stage2 data=$(DATA) backbone=$(BACKBONE) out=$(STAGE2_DIR) $(ARGS)

ablation: ## the paper's Table I grid (appearance x motion x geometry, seeds 42/59/108) on DATA
	$(PAIRINT) ablation data=$(DATA) out=runs/$(DATA)/ablation $(ARGS)

cv: ## leave-one-scene-out cross-validation of Stage 2 on DATA (dev scenes = train + val; DATA=caviar: minutes; the demo's 102 scenes: ARGS=cv.folds=6)
	$(PAIRINT) cv stage2 data=$(DATA) backbone=$(BACKBONE) out=runs/$(DATA)/cv$(BACKBONE_SUFFIX) $(ARGS)

sweep: ## Optuna search: make sweep STAGE=1 TRIALS=20 (STAGE=2 searches the backbone unless BACKBONE= fixes one)
	$(PAIRINT) sweep stage$(STAGE) n_trials=$(TRIALS) data=$(DATA) $(if $(filter 2,$(STAGE)),$(if $(filter none,$(BACKBONE)),,'sweep.params.backbone.choices=[$(BACKBONE)]') $(ARGS),$(STAGE1_ARGS))

ui: ## MLflow UI on the project's store at http://127.0.0.1:5000 (one process, no job executors: answers in seconds)
	$(PY) scripts/mlflow_ui.py --store sqlite:///mlruns/mlflow.db --host 127.0.0.1 --port $(UI_PORT) --workers $(UI_WORKERS)

infer: ## run STAGE1= / STAGE2= checkpoints (default: those of DATA and BACKBONE) on VIDEO with BOXES (or ARGS=detector=hog) into runs/infer
	@[ "$(STAGE1)" = pretrained ] || test -f $(STAGE1) || { echo "make infer: $(STAGE1) does not exist: run make train first, or STAGE1=pretrained STAGE2=pretrained (the shipped models)"; exit 2; }
	@[ "$(STAGE2)" = pretrained ] || test -f $(STAGE2) || { echo "make infer: $(STAGE2) does not exist: run make train first, or STAGE2=pretrained (the shipped Stage 2)"; exit 2; }
	$(PAIRINT) infer input=$(VIDEO) boxes=$(BOXES) stage1=$(STAGE1) stage2=$(STAGE2) out=runs/infer $(ARGS)

bench: ## measured per-stage latency and end-to-end FPS (about a minute); writes runs/bench/bench.json
	$(PAIRINT) bench out=runs/bench $(ARGS)

# the shipped Stage 2 scores per frame (temporal.window_s=0): its 6-fold cv on the mix measured the 0.5 s average worse;
# and it has the relative box aspect (box tracks alone cannot tell a still standing pair from a sitting one; docs/results.md)
pretrained: ## rebuild the default models shipped in pairint/models/pretrained (trained on data=mix) and their card
	$(PAIRINT) train stage1 data=mix out=runs/pretrained/stage1 $(ARGS)
	$(PAIRINT) train stage2 data=mix features=motion features.person_motion.enabled=true features.person_motion.relative_aspect=true temporal.window_s=0 $(if $(CHECKING),,stage1_checkpoint=runs/pretrained/stage1/best.ckpt) out=runs/pretrained/stage2 $(ARGS)
	$(if $(CHECKING),@echo "make pretrained: checked (the models and their card are written after training)",$(PY) -m pairint.tasks.pretrained runs/pretrained/stage1 runs/pretrained/stage2 runs/transfer/transfer.md "make pretrained")

transfer: ## the cross-domain matrices of Stage 1 and Stage 2: train on each of demo / caviar / mix, score every dataset
	$(PAIRINT) transfer stage1 'sources=[demo,caviar,mix]' 'targets=[demo,caviar,eth_ucy]' roots.caviar=../shared/data/caviar roots.eth_ucy=../shared/data/eth_ucy out=runs/transfer $(ARGS)
	$(PAIRINT) transfer stage2 'sources=[demo,caviar,mix]' 'targets=[demo,caviar]' roots.caviar=../shared/data/caviar out=runs/transfer-stage2 $(ARGS)

clean-cache: ## delete cached pair features (data/cache)
	rm -rf data/cache
