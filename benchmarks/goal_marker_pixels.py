"""How many pixels the goal marker covers in each camera view, before and after the crop.

    python benchmarks/goal_marker_pixels.py [--tasks push,pick_and_place,reach] [--episodes 50]

For each task, at the `cpu` (64 px rendered, 56 px crops) and `paper` (100 px, 84 px) sizes, resets
the test episodes (seeds 2e9 + i) and renders each RGB view twice: as it is, and with the goal
marker (Fetch's site `target0`) made transparent. The pixels that differ are the marker's. It
reports per view: the marker's pixels in the full frame, in the centre crop (what the policy sees
when acting), and in the worst random crop (the fewest over every window position a training crop
can take), and how often a training crop can cut part or all of the marker off. It does the same
with the goal moved to the block's centre, which is where a relabelled (hindsight) goal of Push and
Pick-and-Place sits; and again with `--goal-marker visible`. Writes
docs/results/goal_marker/{README.md, marker_pixels.json, marker.png}.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe_machine  # noqa: E402
from dcct.envs import make_env  # noqa: E402

OUT = Path("docs/results/goal_marker")
SIZES = {"cpu": (64, 56), "paper": (100, 84)}
VIEWS = ("eye_in_hand", "eye_to_hand")
SEED_BASE = 2_000_000_000


def marker_masks(env: Any) -> dict[str, np.ndarray]:
    """Per view, the (H, W) pixels the marker changes in the current scene."""
    model = env.fetch.model
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "target0")
    shown = env._renderer.render(env.fetch.data)
    rgba = model.site_rgba[site].copy()
    model.site_rgba[site, 3] = 0.0
    hidden = env._renderer.render(env.fetch.data)
    model.site_rgba[site] = rgba
    return {v: np.any(shown[v] != hidden[v], axis=0) for v in VIEWS}


def move_goal_to_block(env: Any) -> None:
    """Put the goal (and its marker) at the block's centre, as a relabelled goal sits."""
    fetch = env.fetch
    fetch.goal = fetch._utils.get_site_xpos(fetch.model, fetch.data, "object0").copy()
    fetch._render_callback()


def crop_counts(mask: np.ndarray, crop: int) -> tuple[int, int, int]:
    """(in the frame, in the centre crop, in the worst crop window) marker pixels of a mask."""
    size = mask.shape[0]
    centre = (size - crop) // 2
    sums = np.pad(mask.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    windows = sums[crop:, crop:] - sums[:-crop, crop:] - sums[crop:, :-crop] + sums[:-crop, :-crop]
    return int(mask.sum()), int(mask[centre : centre + crop, centre : centre + crop].sum()), int(windows.min())


def measure(task: str, size: int, crop: int, episodes: int, marker: str = "fetch") -> dict[str, Any]:
    env = make_env(task, views=VIEWS, image_size=size, goal_marker=marker)
    counts: dict[str, dict[str, list[tuple[int, int, int]]]] = {"goal": {}, "goal at the block": {}}
    for i in range(episodes):
        env.reset(seed=SEED_BASE + i)
        for v, mask in marker_masks(env).items():
            counts["goal"].setdefault(v, []).append(crop_counts(mask, crop))
        if task != "reach":
            move_goal_to_block(env)
            for v, mask in marker_masks(env).items():
                counts["goal at the block"].setdefault(v, []).append(crop_counts(mask, crop))
    env.close()
    out: dict[str, Any] = {}
    for where, by_view in counts.items():
        for v, rows in by_view.items():
            a = np.array(rows)
            seen = a[:, 0] > 0
            out[f"{where} / {v}"] = {
                "frame_median": float(np.median(a[:, 0])),
                "frame_min": int(a[:, 0].min()),
                "frame_max": int(a[:, 0].max()),
                "centre_crop_median": float(np.median(a[:, 1])),
                "worst_crop_median": float(np.median(a[:, 2])),
                "share_visible": float(seen.mean()),
                "share_a_crop_cuts_some": float((a[:, 2] < a[:, 0])[seen].mean()) if seen.any() else 0.0,
                "share_a_crop_cuts_all": float((a[:, 2] == 0)[seen].mean()) if seen.any() else 0.0,
            }
    return out


def picture(task: str, path: Path) -> None:
    """One reset at each size: each view with the marker's pixels ringed and the centre crop boxed,
    then the eye-to-hand view with the goal at the block, with Fetch's marker and the visible one."""
    columns = [(name, size, crop, v, "fetch") for name, (size, crop) in SIZES.items() for v in VIEWS]
    at_block = [("cpu", *SIZES["cpu"], "eye_to_hand", marker) for marker in ("fetch", "visible")]
    fig = Figure(figsize=(2.4 * (len(columns) + 2), 2.8))
    FigureCanvasAgg(fig)
    for col, (name, size, crop, view, marker) in enumerate([*columns, *at_block]):
        env = make_env(task, views=VIEWS, image_size=size, goal_marker=marker)
        env.reset(seed=SEED_BASE)
        moved = col >= len(columns)
        if moved:
            move_goal_to_block(env)
        frame = env._renderer.render(env.fetch.data)[view].transpose(1, 2, 0)
        mask = marker_masks(env)[view]
        env.close()
        ax = fig.add_subplot(1, len(columns) + 2, col + 1)
        ax.imshow(frame)
        ys, xs = np.nonzero(mask)
        ax.scatter(xs, ys, s=6, facecolors="none", edgecolors="yellow", linewidths=0.6)
        offset = (size - crop) / 2 - 0.5
        ax.add_patch(Rectangle((offset, offset), crop, crop, fill=False, edgecolor="white", linestyle="--"))
        where = f"goal at the block, {marker} marker" if moved else "goal"
        ax.set_title(f"{name} {size} px, {view}\n{where}: {int(mask.sum())} px", fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def page(results: dict[str, Any], episodes: int) -> str:
    m = describe_machine()
    lines = [
        "# The goal marker in pixels",
        "",
        f"Measured by `python benchmarks/goal_marker_pixels.py` on {m['cpu']} (MuJoCo through Mesa EGL): the "
        f"reset frames of {episodes} test episodes per task, each RGB view rendered with and without the marker "
        "(Fetch's 2 cm red sphere `target0`). A pixel is the marker's when the two renders differ there. Worst "
        "crop: the fewest marker pixels over every window a training crop can take. A crop 'cuts' the marker "
        "when some window holds fewer of its pixels than the frame (shares over the frames where it shows). "
        "'goal at the block': the goal moved to the block's centre, where a relabelled goal sits. The `visible` "
        "marker (`--goal-marker visible`) is a 4 cm half-opaque sphere (dcct.envs.goal_marker); with it, the "
        "renders without the marker also differ inside the block, which shows through.",
        "",
        "![the marker's pixels](marker.png)",
        "",
        "| task | size | where / view | px in frame: median (min–max) | centre crop | worst crop | shown | "
        "a crop cuts some | a crop cuts all |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for task, by_size in results.items():
        for size, rows in by_size.items():
            for key, r in rows.items():
                lines.append(
                    f"| {task} | {size} | {key} | {r['frame_median']:.0f} ({r['frame_min']}–{r['frame_max']}) | "
                    f"{r['centre_crop_median']:.0f} | {r['worst_crop_median']:.0f} | {100 * r['share_visible']:.0f}% | "
                    f"{100 * r['share_a_crop_cuts_some']:.0f}% | {100 * r['share_a_crop_cuts_all']:.0f}% |"
                )
    return "\n".join([*lines, ""])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="push,pick_and_place,reach")
    parser.add_argument("--episodes", type=int, default=50)
    args = parser.parse_args()
    tasks = args.tasks.split(",")
    results = {
        task: {
            f"{name} ({size}/{crop}), {marker} marker": measure(task, size, crop, args.episodes, marker)
            for marker in ("fetch", "visible")
            for name, (size, crop) in SIZES.items()
        }
        for task in tasks
    }
    OUT.mkdir(parents=True, exist_ok=True)
    report = {"episodes": args.episodes, "machine": describe_machine(), "results": results}
    (OUT / "marker_pixels.json").write_text(json.dumps(report, indent=2) + "\n")
    picture(tasks[0], OUT / "marker.png")
    (OUT / "README.md").write_text(page(results, args.episodes))
    print(page(results, args.episodes))


if __name__ == "__main__":
    main()
