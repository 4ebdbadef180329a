"""Run directories: what a run writes, and the checks before a run starts or resumes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from dcct.errors import DcctError
from dcct.files import write_text_whole
from dcct.train.config import TrainConfig, config_from_dict, save_config
from dcct.train.config_check import read_json
from dcct.train.run_lock import LOCK_FILE

CONFIG_FILE = "config.json"
CHECKPOINT_FILE = "checkpoint.pt"
SUMMARY_FILE = "summary.json"
EVAL_FIELDS = ("step", "success_last", "success_any", "mean_return", "train_s", "wall_s")
TRAIN_FIELDS = (
    "step",
    "updates",
    "critic_loss",
    "actor_loss",
    "alpha",
    "entropy",
    "q1",
    "target_q",
    "batch_reward",
    "bc_loss",
    "bc_accepted",
    "curl_loss",
    "episode_return",
    "episode_success",
    "steps_per_s",
    "wall_s",
)


def default_run_dir(config: TrainConfig) -> Path:
    return Path("runs") / f"{config.task}-{config.method}-{config.preset}-s{config.seed}"


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise DcctError("--device cuda was asked for but torch sees no CUDA device; use --device cpu or auto")
    return torch.device(name)


def cpu_name() -> str:
    """The CPU's model name (/proc/cpuinfo), or what `platform` knows of it elsewhere."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or "CPU"


def device_name(device: torch.device) -> str:
    if device.type == "cuda":
        return torch.cuda.get_device_name(device)
    return f"cpu ({cpu_name()}, {torch.get_num_threads()} threads)"


def source_commit() -> str:
    """The git commit dcct's source was imported from, with "+dirty" when src/ has uncommitted
    changes; "unknown" outside a git checkout (e.g. installed from a wheel)."""
    import subprocess

    import dcct

    src = Path(dcct.__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(src), "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, timeout=10
        )
        if head.returncode != 0:
            return "unknown"
        dirty = subprocess.run(
            ["git", "-C", str(src), "status", "--porcelain", "--", "."], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def versions() -> dict[str, str]:
    from dcct.data.demos import library_versions

    out = library_versions()
    out["torch"] = torch.__version__
    out["dcct_commit"] = source_commit()
    return out


def run_status(run_dir: Path) -> str:
    """`finished` (summary.json says so), `interrupted` (started, not finished) or `new`."""
    summary = run_dir / SUMMARY_FILE
    if summary.exists():
        try:
            if json.loads(summary.read_text()).get("finished"):
                return "finished"
        except (OSError, ValueError):
            pass
    return "interrupted" if (run_dir / CONFIG_FILE).exists() else "new"


def check_new_run_dir(run_dir: Path) -> None:
    """Refuse a directory that holds a run, or anything else (a lock file left by a failed start aside)."""
    if run_dir.exists() and not run_dir.is_dir():
        raise DcctError(f"--out {run_dir} is a file, not a directory; choose another --out")
    if (run_dir / CONFIG_FILE).exists() or (run_dir / CHECKPOINT_FILE).exists():
        raise DcctError(
            f"{run_dir} already holds a run; pass --resume {run_dir} to continue it, or choose another --out"
        )
    if run_dir.exists() and any(p.name != LOCK_FILE for p in run_dir.iterdir()):
        raise DcctError(f"{run_dir} exists and is not empty; choose another --out")


def prepare_new_run(run_dir: Path, config: TrainConfig, device: torch.device) -> None:
    """Write the resolved config with versions and device into the (locked, checked) run directory."""
    check_new_run_dir(run_dir)
    save_config(config, run_dir / CONFIG_FILE, extra={"versions": versions(), "device_name": device_name(device)})


def load_run_config(run_dir: Path) -> TrainConfig:
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        raise DcctError(f"{run_dir} is not a dcct run directory (no {CONFIG_FILE}); check the path")
    try:
        data: dict[str, Any] = read_json(path, "the run's config")
    except DcctError as exc:
        raise DcctError(f"{exc}; the run cannot be resumed") from None
    if not isinstance(data, dict):
        raise DcctError(f"{path} holds a JSON {type(data).__name__}, not a config object; the run cannot be resumed")
    data.pop("versions", None)
    data.pop("device_name", None)
    return config_from_dict(data)


def check_resume_steps(run_dir: Path, config: TrainConfig, state: dict[str, Any], source: Path) -> None:
    """Refuse a resume whose ``--steps`` is below the step of the checkpoint it resumes (`state`, read
    from `source`); save an extension to config.json, so a later resume and `dcct report` see it."""
    counters = state.get("counters")
    step = counters.get("step") if isinstance(counters, dict) else None
    if not isinstance(step, int) or isinstance(step, bool) or step < 0:
        raise DcctError(f"checkpoint {source} holds no step count; it is damaged, delete it to start over")
    if config.steps < step:
        raise DcctError(
            f"--steps {config.steps} is below the step {step} of {source}; a resumed run only goes on, so pass "
            f"--steps {step} or more (or leave --steps out)"
        )
    path = run_dir / CONFIG_FILE
    if not path.exists():  # a Trainer driven from Python, not `dcct train`, keeps no config.json
        return
    saved = read_json(path, "the run's config")
    if isinstance(saved, dict) and saved.get("steps") != config.steps:
        write_text_whole(path, json.dumps({**saved, "steps": config.steps}, indent=2) + "\n")


#: Config fields a resumed run may change: they do not change what is learned.
RESUME_MAY_CHANGE = ("steps", "device", "sac.compile", "overlap_env", "threads")


def _pop_dotted(tree: dict[str, Any], dotted: str) -> None:
    *parents, leaf = dotted.split(".")
    for name in parents:
        tree = tree.get(name, {})
    tree.pop(leaf, None)


def checkpoint_config_differences(saved: dict[str, Any], config: TrainConfig) -> list[str]:
    """Top-level config keys where a checkpoint's saved config differs from `config`, ignoring
    `RESUME_MAY_CHANGE`. A checkpoint from before a field existed gets that field's preset default."""
    old, new = config_from_dict(saved).to_dict(), config.to_dict()
    for key in RESUME_MAY_CHANGE:
        _pop_dotted(old, key)
        _pop_dotted(new, key)
    return sorted(k for k in new if new[k] != old.get(k))


def check_resume_overrides(saved: TrainConfig, overrides: dict[str, Any]) -> TrainConfig:
    """Apply the overrides a resume may change (`RESUME_MAY_CHANGE`); refuse any other change."""
    changed = saved.with_overrides(overrides)
    for name, value in overrides.items():
        if name in RESUME_MAY_CHANGE:
            continue
        old: Any = saved.to_dict()
        new: Any = changed.to_dict()
        for part in name.split("."):
            old, new = old[part], new[part]
        if old != new:
            raise DcctError(
                f"--{name.replace('_', '-')} {value} differs from the run's {old!r}; a resumed run keeps its config "
                f"(only {', '.join('--' + n.replace('_', '-') for n in RESUME_MAY_CHANGE)} may change); "
                "start a new run with another --out"
            )
    return changed


def clear_logs(run_dir: Path) -> None:
    """Remove the logs of a run that never reached its first checkpoint."""
    import shutil

    for name in ("eval.csv", "train.csv", "pretrain.csv", "bc_pretrain.csv"):
        (run_dir / name).unlink(missing_ok=True)
    for name in ("tb", "videos"):
        shutil.rmtree(run_dir / name, ignore_errors=True)
