"""dcct's version, for every layer that records it (checkpoints, policy files, demo files), without
importing the root package: the installed distribution's metadata, or, in a source tree that was
never installed, the ``version`` of its pyproject.toml."""

from __future__ import annotations

import re
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

UNKNOWN = "0+unknown"


def _source_tree_version() -> str:
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        text = pyproject.read_text(encoding="utf-8")
    except OSError:
        return UNKNOWN
    project = re.search(r"^\[project\]\n(.*?)(?=^\[|\Z)", text, re.M | re.S)
    if project is None or not re.search(r'^name\s*=\s*"dcct"', project.group(1), re.M):
        return UNKNOWN
    found = re.search(r'^version\s*=\s*"([^"]+)"', project.group(1), re.M)
    return found.group(1) if found else UNKNOWN


def package_version() -> str:
    """The version of the dcct being imported."""
    try:
        return version("dcct")
    except PackageNotFoundError:
        return _source_tree_version()


__version__: str = package_version()
