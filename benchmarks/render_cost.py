"""What a render of each camera costs, and what the renderer's settings change in its pixels.

    python benchmarks/render_cost.py [--task push] [--image-size 64] [--renders 200] [--out FILE.json]

Three renderers of the same Fetch scene (10 steps after a reset): MuJoCo's stock one on the model's
own 480x480 framebuffer with 4x multisampling; dcct's, whose framebuffer is the image's size (the
default since issue 59); and dcct's with `multisample` 0. For each camera it reports the median
milliseconds of a render (`update_scene` and `render`) and the mean absolute difference of the
pixels from the stock renderer's, in grey levels (0 means the same image to the byte).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe_machine  # noqa: E402
from dcct.envs import make_env  # noqa: E402
from dcct.envs.cameras import CAMERA_OF_VIEW  # noqa: E402
from dcct.envs.mujoco_import import mujoco  # noqa: E402


def timed_renders(
    renderer: mujoco.Renderer, data: mujoco.MjData, camera: str, renders: int
) -> tuple[float, np.ndarray]:
    times = []
    for _ in range(renders):
        started = time.perf_counter()
        renderer.update_scene(data, camera=camera)
        frame = renderer.render()
        times.append(time.perf_counter() - started)
    return 1000 * statistics.median(times), frame.copy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="push")
    parser.add_argument("--image-size", type=int, default=64)
    parser.add_argument("--renders", type=int, default=200)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    envs = {
        "dcct (framebuffer at the image size)": make_env(args.task, image_size=args.image_size, seed=0),
        "dcct, multisample 0": make_env(args.task, image_size=args.image_size, seed=0, multisample=0),
    }
    for env in envs.values():
        env.reset(seed=5)
        for _ in range(10):
            env.step(np.array([0.3, 0.2, -0.1, 0.0], np.float32))
    first = next(iter(envs.values()))
    stock = mujoco.Renderer(first.mujoco_model, args.image_size, args.image_size)  # the model's 480x480 buffer
    rows: dict[str, dict[str, dict[str, float]]] = {}
    reference: dict[str, np.ndarray] = {}
    for view, camera in CAMERA_OF_VIEW.items():
        ms, reference[view] = timed_renders(stock, first.mujoco_data, camera, args.renders)
        rows.setdefault("MuJoCo's stock renderer (480x480, 4 samples)", {})[view] = {"ms": ms, "mean_abs_diff": 0.0}
    stock.close()
    for name, env in envs.items():
        renderer = env._renderer._renderer
        for view, camera in CAMERA_OF_VIEW.items():
            ms, frame = timed_renders(renderer, env.mujoco_data, camera, args.renders)
            diff = float(np.abs(frame.astype(int) - reference[view].astype(int)).mean())
            rows.setdefault(name, {})[view] = {"ms": ms, "mean_abs_diff": diff}
        env.close()
    print(f"| renderer | {' | '.join(f'{v} (ms) | {v} diff' for v in CAMERA_OF_VIEW)} |")
    print("|---|" + "---|" * 2 * len(CAMERA_OF_VIEW))
    for name, views in rows.items():
        cells = " | ".join(f"{views[v]['ms']:.2f} | {views[v]['mean_abs_diff']:.2f}" for v in CAMERA_OF_VIEW)
        print(f"| {name} | {cells} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        report = {"task": args.task, "image_size": args.image_size, "renders": args.renders, "rows": rows}
        args.out.write_text(json.dumps({**report, "machine": describe_machine()}, indent=2) + "\n")


if __name__ == "__main__":
    main()
