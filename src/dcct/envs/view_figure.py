"""`dcct render`: a labelled picture of every view, for a person to check the cameras (and perturbations)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dcct.envs.pictures import view_to_rgb
from dcct.errors import DcctError
from dcct.files import check_output_file, open_replacing, writing

FIGURE_SUFFIXES = ("", ".png", ".pdf", ".svg", ".jpg", ".jpeg")


def check_figure_out(out: str | os.PathLike[str]) -> None:
    """Refuse, before rendering, an `out` that names no figure format or cannot be written."""
    suffix = Path(out).suffix.lower()
    if suffix not in FIGURE_SUFFIXES:
        raise DcctError(f"--out {out}: {suffix!r} is not a figure format; use one of .png, .pdf, .svg, .jpg")
    check_output_file(out)


def render_views_figure(
    task: str,
    out: str | os.PathLike[str],
    seed: int = 0,
    image_size: int = 100,
    expert_steps: tuple[int, ...] = (0, 8, 20),
) -> Path:
    """Run the scripted expert and save the views at the given steps, one row per step."""
    check_figure_out(out)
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
    return save_figure(fig, out)


def render_perturbations_figure(
    task: str, out: str | os.PathLike[str], perturbations: Sequence[str] | str, seed: int = 0, image_size: int = 100
) -> Path:
    """The reset frame of one seed, clean and under each perturbation: one row each, a column per view."""
    check_figure_out(out)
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
    return save_figure(fig, out)


def save_figure(fig: Any, out: str | os.PathLike[str]) -> Path:
    """Write `fig` whole to `out` (its format from the suffix, PNG without one), then close it."""
    import matplotlib.pyplot as plt

    out = Path(out)
    try:
        with writing(out, "figure"):
            out.parent.mkdir(parents=True, exist_ok=True)
        with open_replacing(out) as f:
            fig.savefig(f, dpi=100, format=out.suffix.lstrip(".").lower() or "png")
    except ValueError as exc:  # matplotlib's "Format 'x' is not supported"
        raise DcctError(f"--out {out}: {str(exc).splitlines()[0]}; name a .png file") from None
    finally:
        plt.close(fig)
    return out
