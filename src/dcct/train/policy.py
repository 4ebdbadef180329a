"""Load a trained policy from a run directory or a checkpoint file, and evaluate it."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dcct.agents.protocol import Agent
from dcct.errors import DcctError
from dcct.files import write_text_whole
from dcct.methods import require_pixels
from dcct.train.build import build_policy
from dcct.train.checkpoint import load_latest, previous_path
from dcct.train.checkpoint_content import check_policy_state, saved_config
from dcct.train.config import TrainConfig, config_from_dict
from dcct.train.evaluate import EVAL_SEED_BASE, EvalResult, evaluate
from dcct.train.run_dir import CHECKPOINT_FILE, resolve_device
from dcct.train.video import write_episode_video
from dcct.train.wiring import ObservationWiring

#: Written next to the checkpoint by `evaluate_robustness`.
ROBUSTNESS_FILE = "robustness.json"


def checkpoint_path(target: str | Path) -> Path:
    target = Path(target)
    path = target / CHECKPOINT_FILE if target.is_dir() else target
    if not (path.is_file() or previous_path(path).is_file()):
        raise DcctError(
            f"{target}: no checkpoint found (expected a run directory with {CHECKPOINT_FILE}, a .pt file, "
            "or a policy file from `dcct export`)"
        )
    return path


@dataclass
class SavedRun:
    """A training checkpoint's policy: its agent, config, counters, and the wiring that makes its envs."""

    agent: Agent
    config: TrainConfig
    counters: dict[str, Any]
    wiring: ObservationWiring
    path: Path
    """The checkpoint file it was read from (checkpoint.prev.pt when the latest was damaged)."""


def load_checkpoint_policy(target: str | Path, device: str = "auto") -> SavedRun:
    """The policy saved in a run directory or a checkpoint file (the whole agent; `dcct.load_policy`
    reads exported policy files instead)."""
    path = checkpoint_path(target)
    state, path = load_latest(path, check=check_policy_state)
    config = config_from_dict(saved_config(state, path))
    agent, wiring = build_policy(config, resolve_device(device))
    try:
        agent.load_state_dict(state["agent"])
    except (RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0]
        raise DcctError(f"checkpoint {path} does not fit method {config.method} ({first})") from None
    return SavedRun(agent, config, state["counters"], wiring, path)


def evaluate_saved_policy(
    target: str | Path, episodes: int = 20, seed_base: int = EVAL_SEED_BASE, video: bool = False, device: str = "auto"
) -> tuple[EvalResult, str]:
    if episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    run = load_checkpoint_policy(target, device)
    agent, config, counters = run.agent, run.config, run.counters
    if video and not run.wiring.renders:
        raise DcctError(f"{config.method} renders nothing, so it has no video; run `dcct eval` without --video")
    env = run.wiring.make_eval_env()
    try:
        result = evaluate(agent, env, episodes, record_first=video, seed_base=seed_base)
    finally:
        env.close()
    path = checkpoint_path(target)
    if video:
        write_episode_video(
            path.parent / "videos" / f"eval_cli_step{counters['step']:07d}_seed{seed_base}.mp4", result.frames
        )
    return result, f"{path} ({config.method} on {config.task}, step {counters['step']})"


def _rates(result: EvalResult) -> dict[str, Any]:
    return {
        "success_last": result.success_last,
        "success_any": result.success_any,
        "mean_return": result.mean_return,
        "successes": [int(x) for x in result.successes],
    }


def robustness_path(target: str | Path) -> Path:
    """Where `evaluate_robustness` writes its report: next to the checkpoint (in the run directory)."""
    return checkpoint_path(target).parent / ROBUSTNESS_FILE


def evaluate_robustness(
    target: str | Path,
    perturbations: Sequence[str] | str,
    episodes: int = 20,
    seed_base: int = EVAL_SEED_BASE,
    device: str = "auto",
    write: bool = True,
) -> dict[str, Any]:
    """Evaluate a saved policy on the clean env and under each visual perturbation.

    Every condition uses the same evaluation seeds (``seed_base + i``), so the episodes differ only
    in what the cameras see. Returns (and, with `write`, saves as `robustness_path(target)`):
    ``{"episodes", "seed_base", "method", "task", "step", "run", "checkpoint", "clean": {success_last, success_any,
    mean_return, successes}, "perturbations": {name: {..., "kept"}}}``, where ``successes`` is each
    episode's last-step success (0/1, in seed order) and ``kept`` the perturbed last-step success
    over the clean one (None when the clean rate is 0). ``run`` is the run directory's name and
    ``checkpoint`` the file's name in it, so that a copy of the report names no machine's path.
    """
    from dcct.envs.perturb import parse_perturbations

    names = parse_perturbations(perturbations)
    if episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    run = load_checkpoint_policy(target, device)
    agent, config, counters = run.agent, run.config, run.counters
    require_pixels(config.spec, "dcct eval --perturb")  # visual perturbations need pixels
    env: Any = run.wiring.make_eval_env()
    try:
        clean = _rates(evaluate(agent, env, episodes, seed_base=seed_base))
        perturbed = {}
        for name in names:
            env.set_perturbation(name)
            measured = _rates(evaluate(agent, env, episodes, seed_base=seed_base))
            kept = measured["success_last"] / clean["success_last"] if clean["success_last"] > 0 else None
            perturbed[name] = {**measured, "kept": kept}
    finally:
        env.close()
    report = {
        "episodes": episodes,
        "seed_base": seed_base,
        "method": config.method,
        "task": config.task,
        "step": int(counters["step"]),
        "run": run.path.parent.name,
        "checkpoint": run.path.name,
        "clean": clean,
        "perturbations": perturbed,
    }
    if write:
        write_text_whole(robustness_path(target), json.dumps(report, indent=2) + "\n")
    return report
