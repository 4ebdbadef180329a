"""Suite-wide setup.

Tiers: `pytest -m "not slow"` (`make test-fast`) runs the pure tests, which never import MuJoCo;
a test module that needs the envs, a training run, a sweep or a benchmark is marked slow, whole
(`pytestmark = pytest.mark.slow`) or test by test. tests/test_fast_tier.py checks the split.
"""

import os

# Rendering is headless; set the backend before any test imports mujoco (dcct.envs.gl would choose it too).
os.environ.setdefault("MUJOCO_GL", "egl")

# `make test` runs the suite in parallel (pytest-xdist, a worker per core). A worker's torch would
# otherwise start a thread per core too, and the workers would fight over the cores (Mesa's
# software renderer already keeps to the calling thread: dcct.envs.gl).
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
