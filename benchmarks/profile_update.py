"""Where one agent update's time goes: torch.profiler over a few updates of one method.

    python benchmarks/profile_update.py --preset cpu --method dcct --updates 20
    python benchmarks/profile_update.py --preset cpu --method ferm --out benchmarks/results/profile_cpu_ferm.txt
    python benchmarks/profile_update.py --task push --privileged-critic true --her-ratio 0.8 --threads 1  # any field

The Trainer is built as `dcct train` builds it and its buffer filled with random steps (the same
set-up as `dcct bench`). After `--warmup` untimed updates, `--updates` updates run under the
profiler. It prints the ops sorted by their own time (self CPU, or self CUDA on a GPU), the wall
time per update, and the share of each encoder stream, and writes the same text to `--out`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile, record_function

from dcct.bench import filled_trainer
from dcct.commands import parse_overrides
from dcct.train.config import preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="cpu", choices=("cpu", "paper"))
    parser.add_argument("--method", default="dcct")
    parser.add_argument("--task", default="reach")
    parser.add_argument("--device", default="auto")
    parser.add_argument("--updates", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--rows", type=int, default=25, help="ops to list")
    parser.add_argument("--out", type=Path, default=None)
    args, rest = parser.parse_known_args()

    config = preset(args.preset, args.task, args.method).with_overrides(
        {"device": args.device, **parse_overrides(rest)}
    )
    with filled_trainer(config) as (trainer, _env):
        agent, buffer, batch_size = trainer.agent, trainer.buffer, trainer.config.sac.batch_size
        cuda = agent.device.type == "cuda"

        def update() -> None:
            with record_function("sample"):
                batch = buffer.sample(batch_size)
            agent.update(batch, trainer.updates)
            trainer.updates += 1

        for _ in range(args.warmup):
            update()
        activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if cuda else [])
        started = time.perf_counter()
        with profile(activities=activities) as prof:
            for _ in range(args.updates):
                update()
            if cuda:
                torch.cuda.synchronize()
        wall_ms = (time.perf_counter() - started) * 1000 / args.updates

    sort = "self_cuda_time_total" if cuda else "self_cpu_time_total"
    header = (
        f"profile of {args.updates} updates: {args.method}, preset {args.preset}, {agent.device}, "
        f"{torch.get_num_threads()} threads, torch {torch.__version__}\n"
        f"wall time per update under the profiler: {wall_ms:.1f} ms\n"
    )
    text = header + prof.key_averages().table(sort_by=sort, row_limit=args.rows)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
