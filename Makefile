# `make run`: install into .venv (created if missing) and run the main job.
# `make test`: install into .venv and run the test suite; `make test-fast`: its pure tests only.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.dcct-installed
export MUJOCO_GL ?= egl
OUT ?= runs/reach-dcct-cpu

.PHONY: install run test test-fast lint bench docs clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU build of torch; a CUDA machine can install its own torch first and skip this.
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

# The main job: dcct's pixel actor on FetchReach at the cpu preset, trained against a privileged
# state critic with goal relabelling (PRIVILEGED TRAINING, docs/privileged_critic.md; the deployed
# policy reads pixels only; its MLPs 256 wide, docs/decisions.md), then a final evaluation and the
# exported policy. Run it again after an interruption and it resumes from the last checkpoint.
run: $(STAMP)
	if [ -f $(OUT)/config.json ]; then $(VENV)/bin/dcct train --resume $(OUT); \
	else $(VENV)/bin/dcct train --preset cpu --task reach --method dcct --privileged-critic true --her-ratio 0.8 --sac.hidden-dim 256 --out $(OUT); fi
	$(VENV)/bin/dcct eval $(OUT) --episodes 20 --video
	$(VENV)/bin/dcct export $(OUT)
	@echo "Results in $(OUT): summary.json (Table 1 metrics), eval.csv, train.csv, videos/, tb/ (tensorboard --logdir $(OUT)/tb), policy.safetensors"

# A worker per core (at most 8); an idle worker takes tests from a busy one's queue.
test: $(STAMP)
	$(PY) -m pytest -q -n auto --maxprocesses 8 --dist worksteal

# ruff (check and format), the import layers and the types (pyproject.toml's [tool.ruff],
# [tool.importlinter] and [tool.mypy]).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

# The pure tests only (no MuJoCo, no training run): under a minute.
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

# The docs site (MkDocs, the pages in docs/ and an API reference from the docstrings) into site/;
# --strict fails on a broken link or reference. Needs no network.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

clean:
	rm -rf $(VENV) runs site
