"""What the repository itself holds: no file names this or any machine's own paths."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: A path that only exists on one machine: a home folder, root's, or a workspace outside the clone.
MACHINE_PATH = re.compile(r"(?<![\w.])/(?:home|root|work|Users)/[\w.-]+")


def test_no_committed_file_holds_a_machine_path():
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    offenders = []
    for name in listed.decode().split("\0"):
        path = ROOT / name
        if not name or path.suffix in (".png", ".npz", ".pt", ".jpg") or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        offenders += [f"{name}: {m.group(0)}" for m in MACHINE_PATH.finditer(text)]
    offenders = [o for o in offenders if not o.startswith("tests/test_repository.py")]
    assert not offenders, offenders[:10]
