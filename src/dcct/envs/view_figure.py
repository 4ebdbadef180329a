"""`dcct render`: a labelled picture of every view, for a person to check the cameras (and perturbations)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dcct.envs.pictures import view_to_rgb


def render_views_figure(
    task: str,
    out: str | os.PathLike[str],
    seed: int = 0,
    image_size: int = 100,
    expert_steps: tuple[int, ...] = (0, 8, 20),
) -> Path:
    """Run the scripted expert and save the views at the given steps, one row per step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dcct.envs import make_env
    from dcct.envs.experts import make_expert

    env = make_env(task, image_size=image_size, seed=seed)
    expert = make_expert(task)
    obs, info = env.reset(seed=seed)
    snapshots: dict[int, dict[str, np.ndarray]] = {}
    for step in range(max(expert_steps) + 1):
        if step in expert_steps:
            snapshots[step] = obs
        obs, _, _, _, info = env.step(expert.act(info["robot_state"], info["desired_goal"]))
    env.close()

    views = env.views
    fig, axes = plt.subplots(
        len(expert_steps), len(views), figsize=(2.6 * len(views), 2.6 * len(expert_steps)), squeeze=False
    )
    for row, step in enumerate(expert_steps):
        for col, view in enumerate(views):
            ax = axes[row, col]
            ax.imshow(view_to_rgb(snapshots[step][view]), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(view)
            if col == 0:
                ax.set_ylabel(f"step {step}")
    fig.suptitle(f"{task}, seed {seed}, {image_size}px (scripted expert)")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def render_perturbations_figure(
    task: str, out: str | os.PathLike[str], perturbations: Sequence[str] | str, seed: int = 0, image_size: int = 100
) -> Path:
    """The reset frame of one seed, clean and under each perturbation: one row each, a column per view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dcct.envs import make_env
    from dcct.envs.perturb import parse_perturbations

    names = parse_perturbations(perturbations)
    env = make_env(task, image_size=image_size, seed=seed)
    rows: list[tuple[str, dict[str, np.ndarray]]] = []
    try:
        for name in (None, *names):
            env.set_perturbation(name)
            obs, _ = env.reset(seed=seed)
            rows.append((name or "clean", obs))
    finally:
        env.close()

    views = env.views
    fig, axes = plt.subplots(len(rows), len(views), figsize=(2.4 * len(views), 2.4 * len(rows) + 0.4), squeeze=False)
    for row, (label, obs) in enumerate(rows):
        for col, view in enumerate(views):
            ax = axes[row, col]
            ax.imshow(view_to_rgb(obs[view]), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(view)
            if col == 0:
                ax.set_ylabel(label)
    fig.suptitle(f"{task}, seed {seed}, {image_size}px: reset frame, clean and perturbed")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / fig.get_figheight()))  # room for the title above the view names
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
