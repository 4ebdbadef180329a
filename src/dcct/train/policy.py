"""Load a trained policy from a run directory or a checkpoint file, and evaluate it."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from dcct.agents.sac import SACAgent
from dcct.envs import FetchPixelsEnv, make_env
from dcct.envs.fetch_state import FetchStateEnv
from dcct.envs.tasks import action_dim
from dcct.errors import DcctError
from dcct.methods import get_method, get_pixel_method
from dcct.train.agent import agent_for
from dcct.train.checkpoint import load_latest, previous_path
from dcct.train.config import TrainConfig, config_from_dict
from dcct.train.evaluate import EVAL_SEED_BASE, EvalResult, evaluate
from dcct.train.run_dir import CHECKPOINT_FILE, resolve_device
from dcct.train.video import write_episode_video
from dcct.views import ALL_VIEWS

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


def load_policy(target: str | Path, device: str = "auto") -> tuple[SACAgent, TrainConfig, dict]:
    """The agent saved at `target`, its config, and the checkpoint's counters."""
    path = checkpoint_path(target)
    torch_device = resolve_device(device)
    state, path = load_latest(path)
    if not isinstance(state.get("config"), str) or "agent" not in state:
        raise DcctError(f"checkpoint {path} holds no dcct training state; pass a run directory or its checkpoint.pt")
    config = config_from_dict(json.loads(state["config"]))
    agent = agent_for(config, action_dim(), torch_device)
    try:
        agent.load_state_dict(state["agent"])
    except (RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0]
        raise DcctError(f"checkpoint {path} does not fit method {config.method} ({first})") from None
    return agent, config, state["counters"]


def evaluate_saved_policy(
    target: str | Path, episodes: int = 20, seed_base: int = EVAL_SEED_BASE, video: bool = False, device: str = "auto"
) -> tuple[EvalResult, str]:
    if episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    agent, config, counters = load_policy(target, device)
    env = _eval_env(config, video)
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


def _eval_env(config: TrainConfig, video: bool = False) -> FetchPixelsEnv | FetchStateEnv:
    """The env a saved policy is evaluated in: every view rendered, or the state env for the oracle."""
    if get_method(config.method).observation == "state":
        if video:
            raise DcctError(f"{config.method} renders nothing, so it has no video; run `dcct eval` without --video")
        return FetchStateEnv(config.task, config.action_repeat)
    return _pixel_env(config)


def _pixel_env(config: TrainConfig) -> FetchPixelsEnv:
    """Every view rendered, so videos and perturbations see the saliency view too."""
    return make_env(
        config.task,
        views=ALL_VIEWS,
        image_size=config.image_size,
        saliency=config.saliency,
        action_repeat=config.action_repeat,
    )


def _rates(result: EvalResult) -> dict[str, float]:
    return {"success_last": result.success_last, "success_any": result.success_any, "mean_return": result.mean_return}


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
) -> dict:
    """Evaluate a saved policy on the clean env and under each visual perturbation.

    Every condition uses the same evaluation seeds (``seed_base + i``), so the episodes differ only
    in what the cameras see. Returns (and, with `write`, saves as `robustness_path(target)`):
    ``{"episodes", "seed_base", "method", "task", "step", "clean": {success_last, success_any,
    mean_return}, "perturbations": {name: {..., "kept"}}}``, where ``kept`` is the perturbed
    last-step success over the clean one (None when the clean rate is 0).
    """
    from dcct.envs.perturb import parse_perturbations

    names = parse_perturbations(perturbations)
    if episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    agent, config, counters = load_policy(target, device)
    get_pixel_method(config.method, "dcct eval --perturb")  # visual perturbations need pixels
    env = _pixel_env(config)
    try:
        clean = _rates(evaluate(agent, env, episodes, seed_base=seed_base))
        perturbed = {}
        for name in names:
            env.set_perturbation(name)
            rates = _rates(evaluate(agent, env, episodes, seed_base=seed_base))
            rates["kept"] = rates["success_last"] / clean["success_last"] if clean["success_last"] > 0 else None
            perturbed[name] = rates
    finally:
        env.close()
    report = {
        "episodes": episodes,
        "seed_base": seed_base,
        "method": config.method,
        "task": config.task,
        "step": int(counters["step"]),
        "checkpoint": str(checkpoint_path(target)),
        "clean": clean,
        "perturbations": perturbed,
    }
    if write:
        robustness_path(target).write_text(json.dumps(report, indent=2) + "\n")
    return report
