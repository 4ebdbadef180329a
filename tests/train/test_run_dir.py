"""What a run directory records about where its code came from."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

import dcct
from dcct.train.run_dir import source_commit, versions


def test_versions_record_the_source_commit():
    src = Path(dcct.__file__).resolve().parent
    head = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode != 0:
        pytest.skip("dcct is not imported from a git checkout here")
    commit = source_commit()
    assert commit.removesuffix("+dirty") == head.stdout.strip()[:12]
    assert versions()["dcct_commit"] == commit
