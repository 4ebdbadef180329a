# `make run`: install into .venv (created if missing) and run the main job.
# `make test`: install into .venv and run the test suite.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.dcct-installed
export MUJOCO_GL ?= egl
OUT ?= runs/quickstart

.PHONY: install run test bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# The CPU build of torch; a CUDA machine can install its own torch first and skip this.
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/dcct demos --task reach --episodes 10 --out $(OUT)/demos_reach.npz --force
	$(VENV)/bin/dcct render --task reach --out $(OUT)/views_reach.png
	@echo "Results: $(OUT)/demos_reach.npz (10 expert demos) and $(OUT)/views_reach.png (all views)"

test: $(STAMP)
	$(PY) -m pytest -q

clean:
	rm -rf $(VENV) runs
