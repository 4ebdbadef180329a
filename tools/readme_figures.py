"""The README's pictures, drawn from the committed results and from the env itself.

    MUJOCO_GL=egl python tools/readme_figures.py [--out docs/images]

Writes into docs/images/:
- reach_cpu_views.png: Reach's three views at the `cpu` preset's 64 px, and the 56 px crops the agent
  sees (a random crop in training, the centre crop when acting);
- reach_curve.png: dcct's current Reach runs, the state oracle (PRIVILEGED) and doing nothing;
- results_chart.png: final success per task and method beside the paper's Table 1;
- robustness_reach.png: the robustness table of docs/results/robustness_reach_cpu.md as a heat map.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

import dcct.envs  # noqa: F401  (before mujoco: picks the headless GL backend)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from status_table import METHODS, ORDER, RESULTS, ROOT, records  # noqa: E402

from dcct.data.augment import center_crop, random_crop  # noqa: E402
from dcct.experiments.figures import (  # noqa: E402
    SeedCurve,
    final_success_chart,
    heatmap_figure,
    seed_curves_figure,
)
from dcct.paper import PAPER_TABLE1  # noqa: E402
from dcct.train.config import preset  # noqa: E402
from dcct.train.run_logs import read_rows  # noqa: E402


def do_nothing() -> dict[str, float]:
    tasks = json.loads((ROOT / RESULTS / "do_nothing.json").read_text())["tasks"]
    return {t: v["success_last"] for t, v in tasks.items()}


def views_and_crops(out: Path, seed: int = 0, expert_steps: int = 12) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from dcct.envs import make_env
    from dcct.envs.experts import make_expert
    from dcct.envs.pictures import view_to_rgb

    config = preset("cpu", "reach", "dcct")
    env = make_env("reach", image_size=config.image_size, seed=seed)
    expert = make_expert("reach")
    obs, info = env.reset(seed=seed)
    for _ in range(expert_steps):  # part of the way, so that the gripper is in the eye-to-hand view
        obs, _, _, _, info = env.step(expert.act(info["robot_state"], info["desired_goal"]))
    env.close()
    batch = {v: torch.from_numpy(obs[v]).unsqueeze(0) for v in env.views}
    rows = {
        f"rendered, {config.image_size} px": batch,
        f"random crop, {config.crop_size} px (training)": random_crop(
            batch, config.crop_size, torch.Generator().manual_seed(1)
        ),
        f"centre crop, {config.crop_size} px (acting)": center_crop(batch, config.crop_size),
    }
    fig = Figure(figsize=(2.2 * len(env.views), 2.3 * len(rows)))
    for r, (label, images) in enumerate(rows.items()):
        for c, view in enumerate(env.views):
            ax = fig.add_subplot(len(rows), len(env.views), r * len(env.views) + c + 1)
            ax.imshow(view_to_rgb(images[view][0].numpy()), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(view, fontsize=10)
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
    fig.suptitle(f"FetchReach at the cpu preset, seed {seed}, after {expert_steps} expert steps", fontsize=10)
    FigureCanvasAgg(fig)
    fig.tight_layout()
    path = out / "reach_cpu_views.png"
    fig.savefig(path, dpi=100)
    return path


def reach_curve(out: Path) -> Path:
    curves = []
    for method in METHODS:
        for r in records("reach", method):
            folder = ROOT / (RESULTS / "cpu_reach" / "actor_own_head" if method == "dcct" else RESULTS / "cpu_reach")
            rows = read_rows(folder / f"{method}_s{r['seed']}_eval.csv")
            curves.append(
                SeedCurve(
                    method,
                    r["seed"],
                    np.array([int(x["step"]) for x in rows]),
                    np.array([float(x["success_last"]) for x in rows]),
                    r["finished"],
                )
            )
    path = out / "reach_curve.png"
    seed_curves_figure(curves, path, "FetchReach, cpu preset (10K env steps)", do_nothing()["reach"])
    return path


def results_chart(out: Path) -> Path:
    measured = {t: {m: [r["final_success"] for r in records(t, m)] for m in METHODS} for t in ORDER}
    paper = {t: {m: PAPER_TABLE1[m].cells[t][2] / 100 for m in ("dcct", "ferm")} for t in ORDER}
    path = out / "results_chart.png"
    final_success_chart(
        measured, do_nothing(), paper, path, "Final success at the cpu preset (measured), and in the paper"
    )
    return path


def robustness_table(page: Path) -> dict[str, dict[str, float]]:
    """The first table of a robustness page: method -> condition -> success (%)."""
    lines = [line for line in page.read_text().splitlines() if line.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    values: dict[str, dict[str, float]] = {}
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) != len(header) or not cells[1].replace(".", "").isdigit():
            break
        values[cells[0]] = {h: float(v) for h, v in zip(header[1:], cells[1:], strict=True)}
    return values


def robustness_heatmap(out: Path) -> Path:
    path = out / "robustness_reach.png"
    heatmap_figure(
        robustness_table(ROOT / RESULTS / "robustness_reach_cpu.md"),
        path,
        "Reach, success (%) under each perturbation, mean of 2 seeds (previous cpu recipe)",
    )
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for draw in (views_and_crops, reach_curve, results_chart, robustness_heatmap):
        print(f"wrote {draw(args.out)}")


if __name__ == "__main__":
    main()
