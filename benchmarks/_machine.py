"""What machine a benchmark ran on, for its results file."""

from __future__ import annotations

import os
import platform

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
