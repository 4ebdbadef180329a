"""What machine a benchmark ran on, and the results file that records it."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

from dcct.train.run_dir import cpu_name


def describe_machine() -> dict[str, str]:
    cpu = cpu_name()
    info = {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "mujoco_gl": os.environ.get("MUJOCO_GL", ""),
    }
    try:
        import torch

        info["torch"] = torch.__version__
        info["device"] = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "cpu"
    except ImportError:
        pass
    return info


def write_results(out: str | Path, report: dict) -> None:
    """Write `report` with the machine it ran on as indented JSON to `out`, creating its folder."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({**report, "machine": describe_machine()}, indent=2) + "\n")
    print(f"wrote {out}")


def portable_run(run: Path) -> str:
    """A run directory as a results file's command names it, without this machine's folders."""
    return str(run) if not run.is_absolute() else f"runs/{run.parent.name}/{run.name}"
