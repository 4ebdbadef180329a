"""Load a trained policy from a run directory or a checkpoint file, and evaluate it."""

from __future__ import annotations

from pathlib import Path

from dcct.agents.sac import SACAgent, make_agent
from dcct.envs import make_env
from dcct.errors import DcctError
from dcct.train.checkpoint import load_checkpoint
from dcct.train.config import TrainConfig, config_from_dict
from dcct.train.evaluate import EVAL_SEED_BASE, EvalResult, evaluate
from dcct.train.run_dir import CHECKPOINT_FILE, resolve_device
from dcct.train.video import write_episode_video
from dcct.views import ALL_VIEWS


def checkpoint_path(target: str | Path) -> Path:
    target = Path(target)
    path = target / CHECKPOINT_FILE if target.is_dir() else target
    if not path.is_file():
        raise DcctError(f"{target}: no checkpoint found (expected a run directory with {CHECKPOINT_FILE}, or a .pt file)")
    return path


def load_policy(target: str | Path, device: str = "auto") -> tuple[SACAgent, TrainConfig, dict]:
    """The agent saved at `target`, its config, and the checkpoint's counters."""
    path = checkpoint_path(target)
    torch_device = resolve_device(device)
    state = load_checkpoint(path, map_location=torch_device)
    if "config" not in state or "agent" not in state:
        raise DcctError(f"checkpoint {path} holds no dcct training state; pass a run directory or its checkpoint.pt")
    config = config_from_dict(state["config"])
    agent = make_agent(config.method, config.image_size, config.crop_size, 4, torch_device,
                       sac_config=config.sac, encoder_config=config.encoder, curl_config=config.curl,
                       svea_config=config.svea)
    try:
        agent.load_state_dict(state["agent"])
    except (RuntimeError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0]
        raise DcctError(f"checkpoint {path} does not fit method {config.method} ({first})") from None
    return agent, config, state["counters"]


def evaluate_saved_policy(target: str | Path, episodes: int = 20, seed_base: int = EVAL_SEED_BASE,
                          video: bool = False, device: str = "auto") -> tuple[EvalResult, str]:
    if episodes < 1:
        raise DcctError(f"--episodes must be at least 1, got {episodes}")
    agent, config, counters = load_policy(target, device)
    env = make_env(config.task, views=ALL_VIEWS, image_size=config.image_size, saliency=config.saliency)
    try:
        result = evaluate(agent, env, episodes, record_first=video, seed_base=seed_base)
    finally:
        env.close()
    path = checkpoint_path(target)
    if video:
        write_episode_video(path.parent / "videos" / f"eval_cli_step{counters['step']:07d}_seed{seed_base}.mp4",
                            result.frames)
    return result, f"{path} ({config.method} on {config.task}, step {counters['step']})"
