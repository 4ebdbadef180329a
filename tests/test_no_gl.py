"""Pure code needs no OpenGL: with every GL library unloadable, the config, the reports and
`dcct.load_policy` import, an exported policy acts, the state env steps, and asking for a renderer
gives the one-line error.

The machine's GL libraries are made unloadable in a fresh interpreter: a `sitecustomize` makes
`ctypes.CDLL` fail for them (PyOpenGL and MuJoCo's GL contexts load them that way), MUJOCO_GL and
PYOPENGL_PLATFORM are unset, and the child checks at the end that no GL library is mapped into it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dcct.envs.gl import NO_BACKEND, choose_gl_backend

sys.path.insert(0, str(Path(__file__).parent / "train"))
from tiny_runs import record_demo_file, tiny  # noqa: E402

GL_LIBRARY = r"lib(EGL|GL|GLX|GLU|OpenGL|OSMesa|GLESv\d|GLdispatch)(\.so|$)"

NO_GL_SITECUSTOMIZE = f"""
import ctypes, os, re

_GL = re.compile(r"^{GL_LIBRARY}")
_load = ctypes.CDLL.__init__

def _no_gl(self, name, *args, **kwargs):
    if name is not None and _GL.match(os.path.basename(os.fspath(name))):
        raise OSError(f"{{name}}: cannot open shared object file: No such file or directory")
    _load(self, name, *args, **kwargs)

ctypes.CDLL.__init__ = _no_gl
"""

#: Run last in each child: the libraries were really unloadable, and none got in another way.
CHECK_NO_GL = f"""
import ctypes, ctypes.util, re
for lib in ("EGL", "OSMesa", "GL", "OpenGL"):
    for name in {{ctypes.util.find_library(lib), f"lib{{lib}}.so.1"}} - {{None}}:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        raise AssertionError(f"{{name}} loaded: the test's GL block does not work")
with open("/proc/self/maps") as f:
    mapped = sorted({{m.group(0) for m in re.finditer(r"/(?:[^/\\s]*/)*{GL_LIBRARY}[^\\s]*", f.read())}})
assert not mapped, mapped
"""


def _without_gl(code: str, site: Path, *args: str) -> subprocess.CompletedProcess:
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(NO_GL_SITECUSTOMIZE)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), env.get("PYTHONPATH")) if p)
    return subprocess.run(
        [sys.executable, *(["-c", code] if code else []), *args], env=env, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, Path, np.ndarray]:
    """A tiny dcct run's exported policy, a rendered observation, and the action it takes here."""
    import dcct
    from dcct.cli import main
    from dcct.envs import make_env

    folder = tmp_path_factory.mktemp("no_gl")
    out = folder / "run"
    assert (
        main(
            tiny(
                record_demo_file(folder),
                "--method",
                "dcct",
                "--steps",
                "20",
                "--init-random-steps",
                "10",
                "--out",
                str(out),
            )
        )
        == 0
    )
    policy_path = folder / "policy.safetensors"
    assert main(["export", str(out), "--out", str(policy_path)]) == 0
    policy = dcct.load_policy(policy_path)
    env = make_env("reach", views=policy.views, image_size=policy.image_size)
    obs, _ = env.reset(seed=11)
    env.close()
    np.savez(folder / "obs.npz", **obs)
    return policy_path, folder / "obs.npz", policy(obs)


@pytest.mark.slow
def test_an_exported_policy_loads_and_acts_without_gl(exported, tmp_path):
    policy_path, obs_path, action_here = exported
    probe = (
        "import json, sys\n"
        "import numpy as np\n"
        "import dcct, dcct.train.config, dcct.experiments.report\n"
        f"policy = dcct.load_policy({str(policy_path)!r})\n"
        f"obs = dict(np.load({str(obs_path)!r}))\n"
        "action = policy(obs)\n"
        + CHECK_NO_GL
        + "print(json.dumps({'action': action.tolist(), 'mujoco': 'mujoco' in sys.modules}))\n"
    )
    child = _without_gl(probe, tmp_path / "site")
    assert child.returncode == 0, child.stderr[-3000:]
    result = json.loads(child.stdout.strip().splitlines()[-1])
    assert result["mujoco"] is False  # acting needs no simulator either
    np.testing.assert_allclose(np.array(result["action"], np.float32), action_here, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_physics_steps_without_gl_and_rendering_says_what_to_install(exported, tmp_path):
    policy_path, _, _ = exported
    probe = (
        "import json, os\nimport numpy as np\n"
        "from dcct.envs import make_env\n"
        "from dcct.envs.fetch_state import FetchStateEnv\n"
        "from dcct.errors import DcctError\n"
        "env = FetchStateEnv('reach')\n"
        "obs, _ = env.reset(seed=3)\n"
        "obs, reward, *_ = env.step(np.zeros(4, np.float32))\n"
        "env.close()\n"
        "try:\n"
        "    make_env('reach', image_size=48)\n"
        "    error = None\n"
        "except DcctError as exc:\n"
        "    error = str(exc)\n"
        + CHECK_NO_GL
        + "print(json.dumps({'state': list(obs['state'].shape), 'reward': reward, 'error': error,"
        " 'mujoco_gl': os.environ.get('MUJOCO_GL')}))\n"
    )
    child = _without_gl(probe, tmp_path / "site")
    assert child.returncode == 0, child.stderr[-3000:]
    result = json.loads(child.stdout.strip().splitlines()[-1])
    assert result == {"state": [13], "reward": -1.0, "error": NO_BACKEND, "mujoco_gl": None}

    cli = _without_gl("", tmp_path / "site", "-m", "dcct.cli", "eval", str(policy_path), "--episodes", "1")
    assert cli.returncode == 2 and cli.stderr == f"error: {NO_BACKEND}\n", cli.stderr[-3000:]


def test_the_users_mujoco_gl_wins(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", " OSMesa")
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    assert choose_gl_backend() == "osmesa"
    assert os.environ["MUJOCO_GL"] == " OSMesa" and os.environ["PYOPENGL_PLATFORM"] == "osmesa"
