"""The version every file records comes from the package metadata, or the source tree's pyproject."""

from __future__ import annotations

import shutil
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import dcct
from dcct.version import UNKNOWN, package_version

ROOT = Path(__file__).resolve().parents[1]


def test_the_version_is_the_installed_distributions():
    assert dcct.__version__ == package_version() == version("dcct")


def _source_tree_version(tree: Path) -> str:
    """`dcct.__version__` in a copy of the package at `tree`, run without site-packages (`-S`), so
    no installed dcct's metadata can be found."""
    (tree / "src" / "dcct").mkdir(parents=True)
    for name in ("__init__.py", "version.py"):
        shutil.copy(ROOT / "src" / "dcct" / name, tree / "src" / "dcct" / name)
    code = f"import sys; sys.path.insert(0, {str(tree / 'src')!r}); import dcct; print(dcct.__version__)"
    out = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True, cwd=tree)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_source_tree_that_was_never_installed_reads_its_pyproject(tmp_path):
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert '\nversion = "' in pyproject
    (tmp_path / "pyproject.toml").write_text(pyproject.replace('\nversion = "', '\nversion = "7.7.', 1))
    assert _source_tree_version(tmp_path) == "7.7." + version("dcct")


def test_without_metadata_or_pyproject_the_version_says_it_is_unknown(tmp_path):
    assert _source_tree_version(tmp_path) == UNKNOWN
