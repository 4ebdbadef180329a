"""The Python steps of benchmarks/gpu.sh, on dcct's own code (matmul peak, CSV logs, the paper's ratio).

    python benchmarks/gpu_check.py sanity PEAKS_JSON
    python benchmarks/gpu_check.py train-steps LIMIT_S BENCH_JSON PRETRAIN_ITERS EVAL_EVERY EVAL_EPISODES
    python benchmarks/gpu_check.py curve EVAL_CSV PNG TITLE
    python benchmarks/gpu_check.py summary OUT_DIR WORK_DIR ELAPSED_S

`sanity` needs a CUDA device; the others run anywhere (tests/test_gpu_check.py runs them on CPU).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dcct.paper import paper_ratio_to_ferm
from dcct.train.run_logs import read_rows

#: Issue 6's target: dcct's training step at most this many times ferm's.
TARGET_RATIO = 1.5
#: `train-steps` keeps the run within this share of its time limit, and between these step counts.
LIMIT_SHARE, LOW_STEPS, HIGH_STEPS = 0.85, 1500, 6000
INIT_RANDOM_STEPS = 1000
EPISODE_STEPS = 50
#: The packages gpu.sh carries or expects in the image: (module, distribution name for its version).
PACKAGES = [
    ("torch", "torch"),
    ("numpy", "numpy"),
    ("mujoco", "mujoco"),
    ("gymnasium", "gymnasium"),
    ("gymnasium_robotics", "gymnasium-robotics"),
    ("pettingzoo", "pettingzoo"),
    ("OpenGL", "PyOpenGL"),
    ("glfw", "glfw"),
    ("cv2", None),
    ("matplotlib", "matplotlib"),
    ("rich", "rich"),
    ("tensorboard", "tensorboard"),
    ("imageio", "imageio"),
    ("PIL", "pillow"),
]


def load_json(path: Path) -> Any:
    """The JSON at `path`, or None when a step that should have written it failed."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


# ------------------------------------------------------------------ sanity (CUDA)


def package_lines() -> list[str]:
    """One line per package: version and where it was imported from, or why it is missing."""
    import importlib
    import importlib.metadata as md

    lines = []
    for module, dist in PACKAGES:
        try:
            m = importlib.import_module(module)
            version = getattr(m, "__version__", None) or (md.version(dist) if dist else "?")
            lines.append(f"  {module:20s} {version:14s} {m.__file__}")
        except Exception as exc:  # report every missing one; the render below then fails
            lines.append(f"  {module:20s} MISSING: {type(exc).__name__}: {exc}")
    return lines


def sanity(peaks_json: Path) -> None:
    """Versions, one render at the paper size, the CUDA device and its matmul peaks -> `peaks_json`."""
    print("python", sys.version.split()[0], sys.executable)
    print("\n".join(package_lines()))
    import cv2
    import numpy as np
    import torch

    from dcct.envs import make_env
    from dcct.flops import matmul_peak

    print(
        "  cv2.saliency:",
        "yes (OpenCV contrib)" if hasattr(cv2, "saliency") else "no: dcct uses its numpy spectral residual",
    )
    env = make_env("reach")  # all three views at 100 px, as the paper preset renders them
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape, np.float32))
    started = time.perf_counter()
    for _ in range(50):
        obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    env_ms = (time.perf_counter() - started) / 50 * 1000
    env.close()
    print(
        "render:", {k: (tuple(v.shape), round(float(v.mean()), 1)) for k, v in obs.items()}, f"{env_ms:.1f} ms/env step"
    )
    assert all(float(v.std()) > 0 for v in obs.values()), "a view rendered as a flat image"

    assert torch.cuda.is_available(), "torch sees no CUDA device"
    dev = torch.device("cuda")
    p = torch.cuda.get_device_properties(dev)
    print(
        f"cuda: {p.name}, {p.multi_processor_count} SMs, {p.total_memory / 2**30:.0f} GiB, torch {torch.__version__}, "
        f"CUDA {torch.version.cuda}, cuDNN {torch.backends.cudnn.version()}"
    )
    peaks = {}
    for name, dtype, tf32 in (
        ("fp32", torch.float32, False),
        ("tf32", torch.float32, True),
        ("bf16", torch.bfloat16, False),
    ):
        torch.backends.cuda.matmul.allow_tf32 = tf32
        peaks[name] = matmul_peak(dev, dtype)
    torch.backends.cuda.matmul.allow_tf32 = False
    print("matmul peaks (8192^3, TFLOP/s):", {k: round(v / 1e12, 1) for k, v in peaks.items()})
    peaks_json.write_text(json.dumps({"peak_flops": peaks, "sanity_env_ms": env_ms, "device": p.name}))


# ------------------------------------------------------------------ training steps


def training_cost_s(
    steps: int,
    env_ms: float,
    step_ms: float,
    pretrain_ms: float,
    pretrain_iters: int,
    eval_every: int,
    eval_episodes: int,
) -> float:
    """Estimated seconds of `dcct train --steps steps`: start-up, 10 demos, CURL, evaluations, steps."""
    fixed = 30 + 600 * env_ms / 1000 + pretrain_iters * pretrain_ms / 1000
    evals = (steps // eval_every + 1) * eval_episodes * EPISODE_STEPS * (env_ms + 5) / 1000
    return fixed + evals + (INIT_RANDOM_STEPS * env_ms + (steps - INIT_RANDOM_STEPS) * step_ms) / 1000


def training_steps(
    limit_s: float, bench: Mapping[str, Any] | None, pretrain_iters: int, eval_every: int, eval_episodes: int
) -> tuple[int, str]:
    """As many steps (a multiple of `eval_every` above LOW_STEPS) as the bench's dcct row says fit."""
    try:
        row = next(r for r in bench["rows"] if r["method"] == "dcct")  # type: ignore[index]
        env_ms, step_ms, pretrain_ms = row["env_ms"], row["step_ms"], row["pretrain_ms"] or row["update_ms"]
    except (TypeError, KeyError, StopIteration) as exc:
        return 3000, f"(no dcct row in the bench: {type(exc).__name__}; default)"

    def cost(steps: int) -> float:
        return training_cost_s(steps, env_ms, step_ms, pretrain_ms, pretrain_iters, eval_every, eval_episodes)

    steps = LOW_STEPS
    while steps + eval_every <= HIGH_STEPS and cost(steps + eval_every) <= LIMIT_SHARE * limit_s:
        steps += eval_every
    return steps, (
        f"(estimated {cost(steps):.0f} s of {limit_s:.0f} s: env {env_ms:.1f} ms, step {step_ms:.1f} ms, "
        f"CURL {pretrain_ms:.1f} ms)"
    )


# ------------------------------------------------------------------ curve


def write_curve(eval_csv: Path, png: Path, title: str) -> None:
    """Success (last and any step) and mean return against env steps, from a run's eval.csv."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = read_rows(eval_csv)
    if not rows:
        raise SystemExit(f"{eval_csv} has no rows")
    step = [int(r["step"]) for r in rows]
    fig = Figure(figsize=(6.4, 4.0), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(step, [float(r["success_last"]) for r in rows], "o-", label="success (last step)")
    ax.plot(step, [float(r["success_any"]) for r in rows], "s--", label="success (any step)")
    ax.set(xlabel="env steps", ylabel="success rate", ylim=(-0.02, 1.02), title=title)
    ax2 = ax.twinx()
    ax2.plot(step, [float(r["mean_return"]) for r in rows], color="grey", alpha=0.6, label="mean return")
    ax2.set_ylabel("mean return")
    handles, labels = ax.get_legend_handles_labels()
    handles2, labels2 = ax2.get_legend_handles_labels()
    ax.legend(handles + handles2, labels + labels2, loc="center right", fontsize=8)
    fig.tight_layout()
    fig.savefig(png)
    print("wrote", png)


# ------------------------------------------------------------------ summary


def _rounded(row: Mapping[str, Any]) -> dict[str, Any]:
    keys = ("env_ms", "update_ms", "step_ms", "pretrain_ms", "peak_mem_mb", "ratio_to_ferm")
    return {k: (round(v, 2) if isinstance(v, float) else v) for k, v in row.items() if k in keys}


def issue6(out: Path) -> dict[str, Any]:
    """dcct's training step over ferm's at each preset, against the target and the paper's ratio."""
    paper = paper_ratio_to_ferm("dcct")
    result: dict[str, Any] = {
        "target": f"dcct step_ms <= {TARGET_RATIO} x ferm step_ms, at the cpu and paper presets",
        "paper_ratio": None if paper is None else round(paper, 2),
    }
    for preset in ("paper", "cpu"):
        bench = load_json(out / f"bench_{preset}.json")
        if not bench:
            result[preset] = "no results"
            continue
        rows = {r["method"]: r for r in bench["rows"]}
        ratio = rows["dcct"]["step_ms"] / rows["ferm"]["step_ms"] if "dcct" in rows and "ferm" in rows else None
        result[preset] = {
            "device": bench["device"],
            "dcct_step_ms": rows.get("dcct", {}).get("step_ms"),
            "ferm_step_ms": rows["ferm"]["step_ms"],
            "ratio": ratio,
            "meets_target": None if ratio is None else ratio <= TARGET_RATIO,
            "rows": {m: _rounded(r) for m, r in rows.items()},
        }
    return result


def training_summary(run: Path) -> dict[str, Any]:
    """The training run: evaluations, the median ms per updating step, and its summary.json."""
    train: dict[str, Any] = {"run_dir": str(run)}
    evals = read_rows(run / "eval.csv") if (run / "eval.csv").exists() else []
    if evals:
        train["evaluations"] = len(evals)
        train["last_eval"] = evals[-1]
    rows = read_rows(run / "train.csv") if (run / "train.csv").exists() else []
    sps = [float(r["steps_per_s"]) for r in rows if int(r["step"]) > INIT_RANDOM_STEPS + 100 and r.get("steps_per_s")]
    if sps:
        train["ms_per_updating_step_median"] = round(1000 / statistics.median(sps), 2)
        train["ms_per_updating_step_note"] = (
            "from train.csv windows after the 1000 random steps (act, env step, update)"
        )
    run_summary = load_json(run / "summary.json")
    if run_summary:
        train.update(
            finished=run_summary["finished"],
            steps=run_summary["steps"],
            metrics=run_summary["metrics"],
            timers=run_summary["timers"],
            pretrain_iterations=run_summary["pretrain_iterations"],
            versions=run_summary["versions"],
        )
    else:
        train["finished"] = False
    return train


def summary(out: Path, work: Path, elapsed_s: float) -> dict[str, Any]:
    """summary.json: every step's status, the matmul peaks, issue 6's ratios, the floor, the training run."""
    steps = []
    for line in (work / "steps.tsv").read_text().splitlines():
        name, status, rc, secs, limit = line.split("\t")
        steps.append({"step": name, "status": status, "exit": rc, "seconds": int(secs), "limit_s": int(limit)})
    result: dict[str, Any] = {"ok": all(s["status"] == "ok" for s in steps), "elapsed_s": elapsed_s, "steps": steps}
    peaks = load_json(work / "peaks.json")
    if peaks:
        result["device"] = peaks["device"]
        result["matmul_peak_tflops"] = {k: round(v / 1e12, 1) for k, v in peaks["peak_flops"].items()}
    result["issue6"] = issue6(out)
    floor = load_json(work / "floor.json")
    if floor:
        result["floor"] = floor
    result["train"] = training_summary(work / "run")
    return result


def print_summary(result: Mapping[str, Any]) -> None:
    train = result["train"]
    print(
        json.dumps(
            {
                "ok": result["ok"],
                "issue6": {
                    p: (
                        v
                        if isinstance(v, str)
                        else {k: v[k] for k in ("dcct_step_ms", "ferm_step_ms", "ratio", "meets_target")}
                    )
                    for p, v in result["issue6"].items()
                    if p in ("paper", "cpu")
                },
                "train": {k: train.get(k) for k in ("steps", "finished", "ms_per_updating_step_median")},
                "last_eval": train.get("last_eval"),
            },
            indent=1,
        )
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="step", required=True)
    p = sub.add_parser("sanity")
    p.add_argument("peaks_json", type=Path)
    p = sub.add_parser("train-steps")
    p.add_argument("limit_s", type=float)
    p.add_argument("bench_json", type=Path)
    for name in ("pretrain_iters", "eval_every", "eval_episodes"):
        p.add_argument(name, type=int)
    p = sub.add_parser("curve")
    p.add_argument("eval_csv", type=Path)
    p.add_argument("png", type=Path)
    p.add_argument("title")
    p = sub.add_parser("summary")
    p.add_argument("out", type=Path)
    p.add_argument("work", type=Path)
    p.add_argument("elapsed_s", type=float)
    args = parser.parse_args(argv)
    if args.step == "sanity":
        sanity(args.peaks_json)
    elif args.step == "train-steps":
        steps, why = training_steps(
            args.limit_s, load_json(args.bench_json), args.pretrain_iters, args.eval_every, args.eval_episodes
        )
        print(steps, why)
    elif args.step == "curve":
        write_curve(args.eval_csv, args.png, args.title)
    else:
        result = summary(args.out, args.work, args.elapsed_s)
        (args.out / "summary.json").write_text(json.dumps(result, indent=2) + "\n")
        print_summary(result)


if __name__ == "__main__":
    main()
