"""The fast tier stays fast: the pure code and the test modules outside the slow tier import no MuJoCo."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).parent

#: Modules that must import without MuJoCo: everything but the envs that render or step physics.
PURE_MODULES = (
    "dcct.metrics",
    "dcct.models",
    "dcct.agents",
    "dcct.agents.factory",
    "dcct.agents.state_sac",
    "dcct.data.replay",
    "dcct.data.augment",
    "dcct.agents.strong_augment",
    "dcct.data.saliency_torch",
    "dcct.train.config",
    "dcct.experiments.report",
    "dcct.experiments.sweep",
    "dcct.envs.tasks",
    "dcct.envs.goal_marker",
    "dcct.paper",
    "dcct.policy_file",
    "dcct.bench",
    "dcct.cli",
)


def _marked_slow(path: Path) -> bool:
    """Whether the module marks all of its tests slow (`pytestmark = pytest.mark.slow`)."""
    tree = ast.parse(path.read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in node.targets):
            return "slow" in ast.unparse(node.value)
    return False


def fast_test_modules() -> list[Path]:
    return sorted(p for p in TESTS.rglob("test_*.py") if not _marked_slow(p))


def _loaded_in_subprocess(code: str) -> list[str]:
    """The heavy modules (mujoco, gymnasium_robotics) that `code` leaves in sys.modules."""
    probe = (
        code
        + "\nimport json, sys\nprint(json.dumps([m for m in ('mujoco', 'gymnasium_robotics') if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=TESTS)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_pure_modules_do_not_import_mujoco():
    assert _loaded_in_subprocess("\n".join(f"import {m}" for m in PURE_MODULES)) == []


def test_fast_test_modules_do_not_import_mujoco():
    """Every test module (and conftest) of the fast tier imports, as pytest would, without MuJoCo."""
    modules = fast_test_modules()
    assert TESTS / "test_metrics.py" in modules and TESTS / "envs" / "test_fetch_pixels.py" not in modules
    dirs = sorted({str(p.parent) for p in modules})
    conftests = sorted(str(p) for p in TESTS.rglob("conftest.py") if str(p.parent) in dirs)
    code = (
        "import importlib.util, sys\n"
        f"sys.path[:0] = {dirs!r}\n"
        f"for i, path in enumerate({conftests + [str(m) for m in modules]!r}):\n"
        "    spec = importlib.util.spec_from_file_location(f'm{i}', path)\n"
        "    sys.modules[spec.name] = module = importlib.util.module_from_spec(spec)\n"
        "    spec.loader.exec_module(module)\n"
    )
    assert _loaded_in_subprocess(code) == []


def test_the_registry_names_what_the_code_builds():
    from dcct.models.config import ENCODER_PRESETS
    from dcct.registry import PRESETS, TABLE1_TASKS, TASK_NAMES

    assert tuple(ENCODER_PRESETS) == PRESETS
    assert sorted(TABLE1_TASKS) == sorted(TASK_NAMES)
